"""ifpc.sim: the MuJoCo harness (world, measurements, closed-loop scenarios, reports) and model cross-checks.

* :mod:`ifpc.sim.mjmodel` - robot model file to ``MjSpec`` (URDF cleaning, root joints);
* :mod:`ifpc.sim.convert` - MuJoCo <-> Pinocchio / ifpc conventions;
* :mod:`ifpc.sim.mjcheck` - MuJoCo's mass, CoM, D11 and momentum with the support foot held;
* :mod:`ifpc.sim.world` - floor, box soles, servos (position actuators + armature), F/T sensors;
* :mod:`ifpc.sim.measure` - contact and F/T wrenches at RF, ZMP, measured state;
* :mod:`ifpc.sim.native` - the measurement of a tick in C (``sim/c/ifpc_sim.c``, built against the mujoco wheel);
* :mod:`ifpc.sim.harness` - the 5 ms control loop with servo interpolation, logging;
* :mod:`ifpc.sim.scenarios` - ``paper`` and ``talos-one-foot`` closed loop (``ifpc sim``);
* :mod:`ifpc.sim.metrics`, :mod:`ifpc.sim.report`, :mod:`ifpc.sim.video` - outputs.

Headless by default: offscreen rendering uses EGL unless MUJOCO_GL says otherwise
(set here, before any module of the package imports MuJoCo).
"""

import os
import sys

#: MUJOCO_GL as MuJoCo saw it when it chose its GL backend (None: unset)
MUJOCO_GL_AT_IMPORT = (os.environ.get("MUJOCO_GL") if "mujoco" in sys.modules
                       else os.environ.setdefault("MUJOCO_GL", "egl"))
