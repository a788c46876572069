<?xml version="1.0"?>
<!--
  Test model (not a real robot): robots/hrp2_sagittal/hrp2_sagittal.xml written as a URDF, the
  same bodies, joints, masses and inertias, except the link `torso` (the MJCF's chest body):
  its inertia ixx = 0.494375, iyy = izz = 0.05 kg m^2 breaks the triangle inequality
  (iyy + izz < ixx). Pinocchio accepts it (positive definite); MuJoCo's compiler refuses it
  ("inertia must satisfy A + B >= C"). The sites RF and hand are massless links on fixed joints.
  For tests/cli/test_bad_input.py: ifpc derive passes, ifpc verify and ifpc sim must give one
  line naming the link and MuJoCo's complaint.
-->
<robot name="triangle_inertia">
  <link name="waist">
    <inertial><origin xyz="-0.01 0 0.05"/><mass value="11.7"/>
      <inertia ixx="0.12675" ixy="0" ixz="0" iyy="0.078" iyz="0" izz="0.12675"/></inertial>
  </link>
  <joint name="hip" type="revolute"><parent link="waist"/><child link="thigh"/><origin xyz="0 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2.2" upper="1.0" effort="300" velocity="10"/></joint>
  <link name="thigh">
    <inertial><origin xyz="0 0 -0.12"/><mass value="8.4"/>
      <inertia ixx="0.0718725" ixy="0" ixz="0" iyy="0.0718725" iyz="0" izz="0.017745"/></inertial>
  </link>
  <joint name="knee" type="revolute"><parent link="thigh"/><child link="shank"/><origin xyz="0 0 -0.3"/>
    <axis xyz="0 1 0"/><limit lower="0" upper="2.6" effort="300" velocity="10"/></joint>
  <link name="shank">
    <inertial><origin xyz="0 0 -0.12"/><mass value="4.6"/>
      <inertia ixx="0.037375" ixy="0" ixz="0" iyy="0.037375" iyz="0" izz="0.00575"/></inertial>
  </link>
  <joint name="ankle" type="revolute"><parent link="shank"/><child link="foot"/><origin xyz="0 0 -0.3"/>
    <axis xyz="0 1 0"/><limit lower="-1.3" upper="0.8" effort="300" velocity="10"/></joint>
  <link name="foot">
    <inertial><origin xyz="0.015 0 -0.065"/><mass value="2.8"/>
      <inertia ixx="0.00587277" ixy="0" ixz="0" iyy="0.0149333" iyz="0" izz="0.0178194"/></inertial>
  </link>
  <joint name="RF_joint" type="fixed"><parent link="foot"/><child link="RF"/><origin xyz="0 0 -0.105"/></joint>
  <link name="RF"/>
  <joint name="chest" type="revolute"><parent link="waist"/><child link="torso"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/><limit lower="-0.5" upper="1.3" effort="300" velocity="10"/></joint>
  <link name="torso">
    <inertial><origin xyz="-0.04 0 0.12"/><mass value="21.0"/>
      <inertia ixx="0.494375" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>
  </link>
  <joint name="head_joint" type="fixed"><parent link="torso"/><child link="head"/><origin xyz="0 0 0.4"/></joint>
  <link name="head">
    <inertial><origin xyz="0 0 0"/><mass value="2.4"/>
      <inertia ixx="0.01616" ixy="0" ixz="0" iyy="0.01616" iyz="0" izz="0.01296"/></inertial>
  </link>
  <joint name="shoulder" type="revolute"><parent link="torso"/><child link="upper_arm"/><origin xyz="0 0 0.28"/>
    <axis xyz="0 1 0"/><limit lower="-3.1" upper="1.0" effort="300" velocity="10"/></joint>
  <link name="upper_arm">
    <inertial><origin xyz="0 0 -0.1"/><mass value="4.0"/>
      <inertia ixx="0.0224333" ixy="0" ixz="0" iyy="0.0224333" iyz="0" izz="0.0032"/></inertial>
  </link>
  <joint name="elbow" type="revolute"><parent link="upper_arm"/><child link="forearm"/><origin xyz="0 0 -0.25"/>
    <axis xyz="0 1 0"/><limit lower="-2.4" upper="0.1" effort="300" velocity="10"/></joint>
  <link name="forearm">
    <inertial><origin xyz="0 0 -0.14"/><mass value="3.1"/>
      <inertia ixx="0.0170952" ixy="0" ixz="0" iyy="0.0170952" iyz="0" izz="0.00189875"/></inertial>
  </link>
  <joint name="hand_joint" type="fixed"><parent link="forearm"/><child link="hand"/><origin xyz="0 0 -0.25"/></joint>
  <link name="hand"/>
</robot>
