"""ifpc.runtime: load generated model folders and run the IFPC control law."""

from .controller import Controller, Reference
from .load import ExtremityState, Model, load

__all__ = ["Controller", "ExtremityState", "Model", "Reference", "load"]
