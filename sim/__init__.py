"""ifpc.sim: the MuJoCo harness (world, measurements, closed-loop scenarios, reports) and model cross-checks.

Headless by default: offscreen rendering uses EGL unless MUJOCO_GL says otherwise
(set here, before any module of the package imports MuJoCo).
"""

import os
import sys

#: the MUJOCO_GL MuJoCo chose its GL backend with (None: MuJoCo was imported before this package)
MUJOCO_GL_AT_IMPORT = None if "mujoco" in sys.modules else os.environ.setdefault("MUJOCO_GL", "egl")
