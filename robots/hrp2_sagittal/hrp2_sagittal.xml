<?xml version="1.0"?>
<!--
  HRP-2-like SAGITTAL (planar) model, both sides lumped: the paper's symmetric
  experiment (section 4), where the left and right limbs move identically, so each
  lumped limb carries the mass (and twice the single-limb inertia) of both sides.

  Kinematic chains (all hinges about +y; a positive rotation moves a point below
  the joint toward -x):
    waist (root, hip joint origin, no joint: the simulator adds slide-x, slide-z, hinge-y)
      thigh [hip] - shank [knee] - foot [ankle]  (site RF, sole box)
      chest [chest] (+ welded head) - upper_arm [shoulder] - forearm [elbow] (site hand)

  Sources (public HRP-2 facts only): Kaneko et al., "Humanoid robot HRP-2", ICRA 2004
  (total mass, overall size), and the commonly published HRP-2 leg and foot dimensions
  and half-sitting posture, as collected in the project issue:
    thigh 0.300 m, shank 0.300 m, ankle to sole 0.105 m;
    foot 0.24 m x 0.137 m, around RF (vertical projection of the ankle on the sole):
      x_front = +0.135, x_back = -0.105, y = +-0.0685;
    total mass 58 kg; CoM about 0.81 m above the sole in half-sitting
      (hip -0.453786, knee 0.872665, ankle -0.418879 rad; hip joint 0.648702 m above the sole).

  PROPOSAL, NOT HRP-2 DATA: the link masses, CoM positions, inertias, the
  waist-to-chest (0.300 m), chest-to-shoulder (0.280 m), chest-to-head (0.40 m) and arm
  lengths (0.25 m + 0.25 m) are not public; they are a plausible proposal chosen so that
  the totals match (58.0 kg, CoM 0.80-0.82 m high and within 1 cm of RF in x at
  half-sitting). The chest joint sits 0.30 m above the hip rather than 0.35 m: with 0.35 m
  the chest CoM would have to sit only ~4 cm above its joint to keep the CoM at 0.81 m.
  Measured at half-sitting (Pinocchio with a root joint, and MuJoCo subtree_com):
  CoM 0.8109 m above RF, -0.1 mm in x; hand 0.232 m in front of RF, 0.810 m high.
  Masses per side: foot 1.4, shank 2.3, thigh 4.2, upper arm 2.0, forearm+hand 1.55;
  single bodies: waist 11.7, chest 21.0, head 2.4 (welded to the chest).
  Lumped: foot 2.8, shank 4.6, thigh 8.4, upper arm 4.0, forearm+hand 3.1.
  Inertias (diagonal, axes aligned with the body frame, about the CoM):
    foot       solid box 0.24 x 0.137 x 0.08, 1.4 kg, x2
    shank      solid cylinder r 0.05,  h 0.30, 2.3 kg, x2
    thigh      solid cylinder r 0.065, h 0.30, 4.2 kg, x2
    waist      solid box 0.20 x 0.30 x 0.20, 11.7 kg
    chest      solid box 0.25 x 0.35 x 0.40, 21.0 kg
    head       solid box 0.18 x 0.18 x 0.22, 2.4 kg
    upper arm  solid cylinder r 0.04,  h 0.25, 2.0 kg, x2
    forearm    solid cylinder r 0.035, h 0.25, 1.55 kg, x2
  (Lumping doubles the single-limb inertia; the m*d^2 terms of the lateral offsets are
  left out, they do not act in the sagittal plane.)

  Half-sitting posture used for the check: hip -0.453786, knee 0.872665,
  ankle -0.418879, chest 0, shoulder -0.2618 (upper arm 15 deg forward),
  elbow -0.5236 (forearm bent 30 deg further forward).
  Geoms other than the sole are visual only (contype/conaffinity 0, mass 0); all mass
  comes from the <inertial> elements (inertiafromgeom="false").
  No floor, actuators or root joint here: the simulator adds them.
-->
<mujoco model="hrp2_sagittal">
  <compiler angle="radian" inertiafromgeom="false"/>

  <worldbody>
    <body name="waist" pos="0 0 0.648702">
      <inertial pos="-0.01 0 0.05" mass="11.7" diaginertia="0.12675 0.078 0.12675"/>
      <geom name="waist_geom" type="box" size="0.1 0.15 0.1" pos="-0.01 0 0.05" contype="0" conaffinity="0" mass="0"/>

      <body name="thigh" pos="0 0 0">
        <joint name="hip" type="hinge" axis="0 1 0" limited="true" range="-2.2 1.0"/>
        <inertial pos="0 0 -0.12" mass="8.4" diaginertia="0.0718725 0.0718725 0.017745"/>
        <geom name="thigh_geom" type="capsule" fromto="0 0 0 0 0 -0.3" size="0.065" contype="0" conaffinity="0" mass="0"/>

        <body name="shank" pos="0 0 -0.3">
          <joint name="knee" type="hinge" axis="0 1 0" limited="true" range="0 2.6"/>
          <inertial pos="0 0 -0.12" mass="4.6" diaginertia="0.037375 0.037375 0.00575"/>
          <geom name="shank_geom" type="capsule" fromto="0 0 0 0 0 -0.3" size="0.05" contype="0" conaffinity="0" mass="0"/>

          <body name="foot" pos="0 0 -0.3">
            <joint name="ankle" type="hinge" axis="0 1 0" limited="true" range="-1.3 0.8"/>
            <inertial pos="0.015 0 -0.065" mass="2.8" diaginertia="0.00587277 0.0149333 0.0178194"/>
            <geom name="sole" type="box" size="0.12 0.0685 0.01" pos="0.015 0 -0.095" contype="1" conaffinity="1" mass="0"/>
            <site name="RF" pos="0 0 -0.105" size="0.01"/>
          </body>
        </body>
      </body>

      <body name="chest" pos="0 0 0.300">
        <joint name="chest" type="hinge" axis="0 1 0" limited="true" range="-0.5 1.3"/>
        <inertial pos="-0.040 0 0.120" mass="21.0" diaginertia="0.494375 0.389375 0.32375"/>
        <geom name="chest_geom" type="box" size="0.125 0.175 0.2" pos="-0.040 0 0.120" contype="0" conaffinity="0" mass="0"/>

        <body name="head" pos="0 0 0.40">
          <inertial pos="0 0 0" mass="2.4" diaginertia="0.01616 0.01616 0.01296"/>
          <geom name="head_geom" type="box" size="0.09 0.09 0.11" contype="0" conaffinity="0" mass="0"/>
        </body>

        <body name="upper_arm" pos="0 0 0.28">
          <joint name="shoulder" type="hinge" axis="0 1 0" limited="true" range="-3.1 1.0"/>
          <inertial pos="0 0 -0.1" mass="4.0" diaginertia="0.0224333 0.0224333 0.0032"/>
          <geom name="upper_arm_geom" type="capsule" fromto="0 0 0 0 0 -0.25" size="0.04" contype="0" conaffinity="0" mass="0"/>

          <body name="forearm" pos="0 0 -0.25">
            <joint name="elbow" type="hinge" axis="0 1 0" limited="true" range="-2.4 0.1"/>
            <inertial pos="0 0 -0.14" mass="3.1" diaginertia="0.0170952 0.0170952 0.00189875"/>
            <geom name="forearm_geom" type="capsule" fromto="0 0 0 0 0 -0.25" size="0.035" contype="0" conaffinity="0" mass="0"/>
            <site name="hand" pos="0 0 -0.25" size="0.01"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
