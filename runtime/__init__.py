"""ifpc.runtime: load generated model folders and run the IFPC control law."""

from .load import ExtremityState, Model, load

__all__ = ["ExtremityState", "Model", "load"]
