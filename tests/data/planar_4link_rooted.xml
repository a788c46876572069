<?xml version="1.0"?>
<!--
  Test model (not a real robot): a planar chain with n = 4 hinges about +y, for tests
  of a planar model whose link count differs from the HRP-2 sagittal model.
  Variant: a planar floating root on `base`: root_x (slide x), root_z (slide z), root_pitch (hinge y), in that order.
  base (root, z = 0.95 m above the sole at q = 0)
    l1 [j1] 0.45 m - l2 [j2] 0.42 m - foot [j3] (ankle 0.08 m above the sole; site RF, sole box)
    arm [j4] 0.30 m above the base origin, site tip 0.40 m further up
  Sole: 0.20 m x 0.10 m, x from -0.07 to +0.13, y +-0.05 around RF.
  Total mass 15.3 kg. Inertias: solid boxes / cylinders (diagonal, about the CoM):
    base box 0.18 x 0.25 x 0.22, 8.0 kg; l1 cylinder r 0.05 h 0.45, 3.0 kg;
    l2 cylinder r 0.04 h 0.42, 2.0 kg; foot box 0.20 x 0.10 x 0.06, 0.8 kg;
    arm cylinder r 0.035 h 0.40, 1.5 kg.
  Keep the three planar_4link*.xml files identical apart from the root joint(s).
-->
<mujoco model="planar_4link_rooted">
  <compiler angle="radian" inertiafromgeom="false"/>

  <worldbody>
    <body name="base" pos="0 0 0.95">
      <joint name="root_x" type="slide" axis="1 0 0"/>
      <joint name="root_z" type="slide" axis="0 0 1"/>
      <joint name="root_pitch" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0.08" mass="8.0" diaginertia="0.0739333 0.0538667 0.0632667"/>
      <geom name="base_geom" type="box" size="0.09 0.125 0.11" pos="0 0 0.08" contype="0" conaffinity="0" mass="0"/>

      <body name="l1" pos="0 0 0">
        <joint name="j1" type="hinge" axis="0 1 0" limited="true" range="-2.0 1.2"/>
        <inertial pos="0 0 -0.2" mass="3.0" diaginertia="0.0525 0.0525 0.00375"/>
        <geom name="l1_geom" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.05" contype="0" conaffinity="0" mass="0"/>

        <body name="l2" pos="0 0 -0.45">
          <joint name="j2" type="hinge" axis="0 1 0" limited="true" range="0 2.5"/>
          <inertial pos="0 0 -0.18" mass="2.0" diaginertia="0.0302 0.0302 0.0016"/>
          <geom name="l2_geom" type="capsule" fromto="0 0 0 0 0 -0.42" size="0.04" contype="0" conaffinity="0" mass="0"/>

          <body name="foot" pos="0 0 -0.42">
            <joint name="j3" type="hinge" axis="0 1 0" limited="true" range="-1.0 0.9"/>
            <inertial pos="0.03 0 -0.05" mass="0.8" diaginertia="0.000906667 0.00290667 0.00333333"/>
            <geom name="sole" type="box" size="0.1 0.05 0.01" pos="0.03 0 -0.07" contype="1" conaffinity="1" mass="0"/>
            <site name="RF" pos="0 0 -0.08" size="0.01"/>
          </body>
        </body>
      </body>

      <body name="arm" pos="0 0 0.3">
        <joint name="j4" type="hinge" axis="0 1 0" limited="true" range="-2.5 2.5"/>
        <inertial pos="0 0 0.2" mass="1.5" diaginertia="0.0204594 0.0204594 0.00091875"/>
        <geom name="arm_geom" type="capsule" fromto="0 0 0 0 0 0.4" size="0.035" contype="0" conaffinity="0" mass="0"/>
        <site name="tip" pos="0 0 0.4" size="0.01"/>
      </body>
    </body>
  </worldbody>
</mujoco>
