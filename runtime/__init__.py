"""ifpc.runtime: load generated model folders and run the IFPC control law.

Modules: `load` (a generated folder as a Python object), `controller` (the C control law through
ctypes), and the motion generator: `curves` (C3 time curves), `references` (the inertial-force
and extremity references of a `Scenario`, eq. 2-5, and their conversion to the controller's
`Reference`), `planning` (the bundled scenarios and `plan_posture`) and `feasibility` (the
contact conditions of eq. 6-10 and the kinematic reach of a reference motion).
"""

from .controller import Controller, Reference
from .load import ExtremityState, Model, load

__all__ = ["Controller", "ExtremityState", "Model", "Reference", "load"]
