<?xml version="1.0"?>
<!--
  Test model (not a real robot): a planar tree that exercises what the hinge-only models do
  not - slides (one on the path to the support foot, so it is reversed by re-rooting), hinges
  about -y, placements rotated about y (euler), and an extremity site rotated out of the
  plane (only its pose sees that rotation). Used by tests/derive/test_sympy_backend.py.
  torso (root) - thigh [lift, slide z] - shank [knee, hinge -y] - foot [ankle] (site RF)
               - arm [sh, hinge -y] - hand [reach, slide x] (site tip)
  Inertias are diagonal, about the CoM, chosen to satisfy the triangle inequality.
-->
<mujoco model="slide"><compiler angle="radian" inertiafromgeom="false"/><worldbody>
<body name="torso" pos="0 0 1.0"><inertial pos="0.01 0.02 0.2" mass="5.0" diaginertia="0.1 0.12 0.08"/>
<body name="thigh" pos="0.02 0 -0.05" euler="0 0.2 0"><joint name="lift" type="slide" axis="0 0 1"/>
<inertial pos="0 0 -0.1" mass="2.0" diaginertia="0.02 0.025 0.01"/>
<body name="shank" pos="0 0 -0.4" euler="0 -0.2 0"><joint name="knee" type="hinge" axis="0 -1 0"/>
<inertial pos="0.01 0 -0.2" mass="1.5" diaginertia="0.02 0.022 0.004"/>
<body name="foot" pos="0 0 -0.45"><joint name="ankle" type="hinge" axis="0 1 0"/>
<inertial pos="0.03 0 -0.04" mass="0.7" diaginertia="0.001 0.003 0.003"/><site name="RF" pos="0 0 -0.08"/>
</body></body></body>
<body name="arm" pos="0 0 0.4" euler="0 -0.7 0"><joint name="sh" type="hinge" axis="0 -1 0"/>
<inertial pos="0 0 -0.2" mass="1.0" diaginertia="0.01 0.012 0.002"/>
<body name="hand" pos="0.1 0 -0.3"><joint name="reach" type="slide" axis="1 0 0"/>
<inertial pos="0.02 0 0" mass="0.3" diaginertia="0.001 0.001 0.001"/>
<site name="tip" pos="0.05 0 0.01" euler="0.2 0 0.4"/></body></body>
</body></worldbody></mujoco>
