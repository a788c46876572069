"""Load a generated folder as a Python object: compile it once (cached by content hash), call it through ctypes.

    model = ifpc.runtime.load("generated/talos_rf")
    model.d21(theta)            # (nt, nj) numpy array
    model.extremity("right_hand", theta, dtheta).jac

A folder derived with `--real float` loads the same way (`model.real == "float"`): inputs are
rounded to float32 on the way in, outputs widened back to float64 numpy arrays.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ifpc.bundled import generated_folder
from ifpc.conventions import as_rows, as_six
from ifpc.manifest import Manifest

from .build import BuildError, build_shared, folder_hash

__all__ = ["BuildError", "ExtremityState", "Model", "REALS", "load"]   # BuildError: for ifpc.cli

# C type of a folder's `real` (MANIFEST.json) -> (ctypes type, numpy dtype).
REALS = {"double": (ctypes.c_double, np.float64), "float": (ctypes.c_float, np.float32)}


@dataclass(frozen=True)
class ExtremityState:
    """An extremity relative to B: pose (4x4), Jacobian over its chain joints, J' dtheta, and those joints."""

    pose: np.ndarray
    jac: np.ndarray
    jdot_dtheta: np.ndarray
    joints: list[int]


class Model:
    """A compiled generated folder. All arrays are float64 numpy arrays in the folder's conventions.

    `real` is the folder's C type ("double" or "float"); a float folder is called with its
    inputs rounded to float32 and returns its float32 results widened to float64.
    """

    def __init__(self, folder: Path):
        self.folder = Path(folder).resolve()
        if not (self.folder / "MANIFEST.json").is_file():
            raise FileNotFoundError(f"{self.folder}: no MANIFEST.json (not a folder written by `ifpc derive`)")
        #: the folder's typed MANIFEST.json (ifpc.manifest.Manifest)
        self.manifest: Manifest = Manifest.load(self.folder)
        robot = self.manifest.robot
        self.real: str = self.manifest.real
        self._ctype, self._dtype = REALS[self.real]
        self.name: str = robot.name
        self.nj: int = robot.nj
        self.nt: int = robot.nt
        self.mass: float = robot.mass
        self.planar: bool = robot.planar
        self.joint_names: list[str] = list(robot.joint_names)
        self.extremity_joints: dict[str, list[int]] = {e.name: list(e.joints) for e in robot.extremities}
        self.extremity_names = list(self.extremity_joints)
        sources = sorted((self.folder / "src").glob("*.c"))
        self.library_path = build_shared(sources, [self.folder / "include"], self.name, folder_hash(self.folder))
        self.lib = ctypes.CDLL(str(self.library_path))
        self._fields = self.manifest.terms_fields

        class Terms(ctypes.Structure):
            _fields_ = [(f.name, self._ctype * f.size) for f in self._fields]

        self._terms_type = Terms
        dptr = ctypes.POINTER(self._ctype)
        for f in self.manifest.functions:
            fn = getattr(self.lib, f"{self.name}_{f.name}")
            fn.restype = ctypes.c_int
            fn.argtypes = [dptr] * (len(f.inputs) + len(f.outputs))
        fn = getattr(self.lib, f"{self.name}_terms")
        fn.restype = ctypes.c_int
        fn.argtypes = [dptr, dptr, ctypes.POINTER(Terms)]

    # -- calls ---------------------------------------------------------------------
    def _vec(self, x, what: str) -> np.ndarray:
        a = np.ascontiguousarray(x, dtype=self._dtype)
        if a.shape != (self.nj,):
            raise ValueError(f"{what}: expected shape ({self.nj},), got {a.shape}")
        return a

    def call(self, name: str, *inputs) -> list[np.ndarray]:
        """Call `<prefix>_<name>` and return its outputs as arrays shaped (rows, cols) or (rows,)."""
        spec = self.manifest.function(name)
        if len(inputs) != len(spec.inputs):
            raise TypeError(f"{name} takes {len(spec.inputs)} inputs ({', '.join(spec.inputs)})")
        args = [self._vec(x, n) for x, n in zip(inputs, spec.inputs)]
        outs = [np.zeros(o.size, dtype=self._dtype) for o in spec.outputs]
        ptrs = [a.ctypes.data_as(ctypes.POINTER(self._ctype)) for a in args + outs]
        rc = getattr(self.lib, f"{self.name}_{name}")(*ptrs)
        if rc != 0:
            raise RuntimeError(f"{self.name}_{name} returned {rc}")
        if self._dtype is not np.float64:
            outs = [o.astype(np.float64) for o in outs]
        return [o.reshape(s.rows, s.cols) if s.cols > 1 else o for o, s in zip(outs, spec.outputs)]

    def com(self, theta): return self.call("com", theta)[0]
    def momentum(self, theta, dtheta): return self.call("momentum", theta, dtheta)[0]
    def d21(self, theta): return self.call("d21", theta)[0].reshape(self.nt, self.nj)
    def vc2(self, theta, dtheta): return self.call("vc2", theta, dtheta)[0]
    def g2(self, theta): return self.call("g2", theta)[0]
    def mass_matrix(self, theta): return self.call("mass_matrix", theta)[0].reshape(self.nj, self.nj)
    def bias(self, theta, dtheta): return self.call("bias", theta, dtheta)[0]
    def gravity(self, theta): return self.call("gravity", theta)[0]

    def base_pose(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """(pose of B in S (4x4), twist Jacobian (nt x nj) in S axes)."""
        pose, jac = self.call("base_pose", theta)
        return pose, jac.reshape(self.nt, self.nj)

    def extremity(self, name: str, theta, dtheta) -> ExtremityState:
        if name not in self.extremity_joints:
            raise KeyError(f"no extremity '{name}' (have: {', '.join(self.extremity_names)})")
        pose, jac, acc = self.call(f"extremity_{name}", theta, dtheta)
        joints = self.extremity_joints[name]
        return ExtremityState(pose, jac.reshape(self.nt, len(joints)), acc, joints)

    def extremity_in_s(self, name: str, theta) -> tuple[np.ndarray, np.ndarray]:
        """(pose of extremity `name` in S (4x4), its twist Jacobian relative to S over all theta (nt x nj:
        velocity of its origin ; angular velocity, S axes; planar: rows x, z, pitch))."""
        theta = np.asarray(theta, dtype=float)
        T_sb, J_b = self.base_pose(theta)
        ext = self.extremity(name, theta, np.zeros(self.nj))
        T = T_sb @ ext.pose
        J, Je = as_six(J_b), as_six(ext.jac)
        # v_E = v_B + w_B x (p_E - p_B) + R_SB ^Bv_E,  w_E = w_B + R_SB ^Bw_E  (section 3.1: ^B xi = xi - xi_B)
        r = T[:3, 3] - T_sb[:3, 3]
        J[:3] -= np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]]) @ J[3:]
        R = T_sb[:3, :3]
        J[:3, ext.joints] += R @ Je[:3]
        J[3:, ext.joints] += R @ Je[3:]
        return T, as_rows(J, self.nt)

    def terms(self, theta, dtheta) -> dict[str, np.ndarray]:
        """Every term from the combined `<prefix>_terms` hot path, by struct field name."""
        t, d = self._vec(theta, "theta"), self._vec(dtheta, "dtheta")
        out = self._terms_type()
        dptr = ctypes.POINTER(self._ctype)
        rc = getattr(self.lib, f"{self.name}_terms")(t.ctypes.data_as(dptr), d.ctypes.data_as(dptr), ctypes.byref(out))
        if rc != 0:
            raise RuntimeError(f"{self.name}_terms returned {rc}")
        res = {}
        for f in self._fields:
            a = np.array(getattr(out, f.name), dtype=np.float64)
            res[f.name] = a.reshape(f.rows, f.cols) if f.cols > 1 else a
        return res


def load(folder) -> Model:
    """Compile (if needed) and load a folder written by `ifpc derive`, or a bundled robot's by name."""
    return Model(generated_folder(folder))
