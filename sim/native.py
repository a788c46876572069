"""The measurement of one control tick in C (``sim/c/ifpc_sim.c``), called once per tick through ctypes.

The library is compiled once per content (its sources, the mujoco wheel's headers, the compiler and flags:
:mod:`ifpc.runtime.build`'s cache) against the headers and the ``libmujoco`` that the installed mujoco wheel
ships, so that it reads the very ``mjModel`` and ``mjData`` the Python bindings hold (``_address``).

    plan = native.plan(world, frames)        # ids and addresses of what a sample reads, once per world
    out = native.sample(world, plan)         # one fresh array: plan.field(out, "com"), plan.foot(out, k, ...)
"""

from __future__ import annotations

import ctypes
import functools
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ifpc.conventions import G0
from ifpc.runtime import build

__all__ = ["Plan", "plan", "sample", "library", "Accel"]

C = Path(__file__).resolve().parent / "c"
MUJOCO = Path(mujoco.__file__).resolve().parent

# The layout of a sample (ifpc_sim.h): the head's fields, then per foot, then per frame, each (name, size).
HEAD = (("theta", "nj"), ("dtheta", "nj"), ("base_pose", 16), ("base_twist", 6), ("com", 3), ("com_vel", 3),
        ("momentum", 6), ("rf", 3), ("support_R", 9), ("wrench", 6), ("wrench_ft", 6))
FOOT = (("wrench", 6), ("R", 9), ("p", 3))
FRAME = (("T_S", 16), ("T_B", 16), ("vel_B", 6))

def _mujoco_library() -> Path:
    libs = sorted(MUJOCO.glob("libmujoco.so*"))
    if not libs:
        raise build.BuildError(f"no libmujoco.so* beside the mujoco package in {MUJOCO}")
    return libs[0]


@functools.cache
def library() -> ctypes.CDLL:
    """The compiled measurement (built on first use, then from the cache)."""
    lib = _mujoco_library()
    include = MUJOCO / "include"
    headers = sorted((include / "mujoco").glob("*.h"))
    sources = sorted(C.glob("*.c"))
    flags = ("-isystem", str(include))  # mujoco's headers are C11: not held to -pedantic C99
    link = (f"-L{lib.parent}", f"-l:{lib.name}", f"-Wl,-rpath,{lib.parent}")
    # the library is named by its path and version (in the flags), not hashed: 7.5 MB read at every start
    key = build.content_key([*sources, *sorted(C.glob("*.h")), *headers], compiler=build.compiler(),
                            flags=(*build.CFLAGS, *flags, *link, mujoco.__version__))
    cdll = ctypes.CDLL(str(build.build_shared(sources, [C], "ifpc_sim", key, extra=flags, link=link)))
    vp = ctypes.c_void_p
    cdll.ifpc_sim_size.argtypes, cdll.ifpc_sim_size.restype = [ctypes.c_int] * 3, ctypes.c_int
    cdll.ifpc_sim_sample.argtypes, cdll.ifpc_sim_sample.restype = [vp] * 6, ctypes.c_int
    cdll.ifpc_sim_accel.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_double] + [vp] * 6
    cdll.ifpc_sim_accel.restype = None
    return cdll


@dataclass(frozen=True)
class Plan:
    """What one world's samples read (ifpc_sim.h's integer and real plans) and where each field lands."""

    model: mujoco.MjModel
    ip: np.ndarray             # int32
    dp: np.ndarray             # float64
    size: int                  # reals per sample
    head: dict                 # field name -> slice of a sample
    foot_base: int             # start of the first foot's block
    frame_base: int            # start of the first frame's block
    nf: int
    nk: int
    addr: tuple                # (ip, dp) addresses for the C call (the arrays above keep them alive)

    def __reduce__(self):  # a copy (pickled, deep-copied) has its own arrays: their addresses are taken again
        return _plan, (self.model, self.ip, self.dp, self.size, self.head, self.foot_base, self.frame_base, self.nf,
                       self.nk)

    def field(self, out: np.ndarray, name: str) -> np.ndarray:
        return out[self.head[name]]

    def foot(self, out: np.ndarray, k: int, name: str) -> np.ndarray:
        f, b = _FOOT[name], self.foot_base + _FOOT_LEN * k
        return out[b + f.start:b + f.stop]

    def frame(self, out: np.ndarray, k: int, name: str) -> np.ndarray:
        f, b = _FRAME[name], self.frame_base + _FRAME_LEN * k
        return out[b + f.start:b + f.stop]


def _slices(fields, nj: int = 0) -> dict:
    """name -> slice of each field, laid out in order from 0 (a size "nj": nj reals)."""
    at, o = {}, 0
    for name, n in fields:
        n = nj if n == "nj" else n
        at[name] = slice(o, o + n)
        o += n
    return at


_FOOT, _FRAME = _slices(FOOT), _slices(FRAME)
_FOOT_LEN, _FRAME_LEN = sum(n for _, n in FOOT), sum(n for _, n in FRAME)


def plan(world, frames: dict | None = None) -> Plan:
    """The plan of ``world``'s samples with ``frames`` (name -> (mjtObj body or site, id), in order)."""
    nj, feet, frames = world.nj, world.feet, dict(frames or {})
    if not feet:
        raise ValueError("the world has no foot: nothing to measure the ground wrench under")
    ip = [nj, len(feet), len(frames), world.base_body, world.root_body, world.floor_geom, world.support.site,
          *np.asarray(world.theta_qadr).tolist(), *np.asarray(world.theta_dadr).tolist()]
    for f in feet:
        ip += [f.site, f.sole_geom, f.ft_site, f.ft_body, f.force_adr, f.torque_adr]
    for kind, i in frames.values():
        ip += [int(kind), int(i)]
    dp = [world.mass] + [float(f.subtree_mass * G0) for f in feet]
    head = _slices(HEAD, nj)
    o = head[HEAD[-1][0]].stop
    size = o + _FOOT_LEN * len(feet) + _FRAME_LEN * len(frames)
    lib_size = library().ifpc_sim_size(nj, len(feet), len(frames))
    if lib_size != size:
        raise RuntimeError(f"ifpc_sim.c writes {lib_size} reals per sample, sim/native.py lays out {size}")
    return _plan(world.model, np.array(ip, dtype=np.int32), np.array(dp, dtype=np.float64), size, head, o,
                 o + _FOOT_LEN * len(feet), len(feet), len(frames))


def _plan(model, ip, dp, *rest) -> Plan:
    """A Plan of these arrays (contiguous, made here or unpickled) with their addresses."""
    ip, dp = np.ascontiguousarray(ip, dtype=np.int32), np.ascontiguousarray(dp, dtype=np.float64)
    return Plan(model, ip, dp, *rest, (ip.ctypes.data, dp.ctypes.data))


def sample(world, p: Plan, point=None) -> np.ndarray:
    """One sample of ``world.data`` (runs mj_subtreeVel), wrenches about ``point`` (default RF), as a fresh array."""
    if p.model is not world.model:
        raise ValueError("the plan was made for another model")
    out = np.empty(p.size)
    pt = None
    if point is not None:
        pt = np.ascontiguousarray(point, dtype=np.float64)
        if pt.shape != (3,):
            raise ValueError(f"point: expected 3 coordinates, got shape {pt.shape}")
        pt = pt.ctypes.data
    rc = library().ifpc_sim_sample(world.model._address, world.data._address, *p.addr, pt, out.ctypes.data)
    if rc != 0:
        raise ValueError("the sample plan names an object the model does not have")
    return out


class Accel:
    """The accel servo interpolation of a control period in C (ifpc_sim_accel) for fixed step times ``tau`` (k,)
    (the steps' ends, the last one the period ``h``), their smoothstep factors ``smooth``, ``dsmooth`` (k,) and
    the servos' ``kv_kp`` (nj,): ``plan(ps, vs, p1, v1)`` returns the steps' servo controls (k - 1, nj) and the
    period's end (position, velocity), fresh arrays."""

    def __init__(self, tau, smooth, dsmooth, kv_kp):
        self.tau = np.ascontiguousarray(np.ravel(tau), dtype=np.float64)
        self.sd = np.ascontiguousarray(np.stack((np.ravel(smooth), np.ravel(dsmooth))), dtype=np.float64)
        self.source = kv_kp   # the array given: a plan for other servos needs another Accel
        self.kv_kp = np.ascontiguousarray(kv_kp, dtype=np.float64)
        n, nj = self.tau.size - 1, self.kv_kp.size
        self.inp = np.empty((4, nj))
        self.end = np.empty((2, nj))
        self.ctrl = np.empty((n, nj))
        self._args = (n, nj, float(self.tau[-1]), self.tau.ctypes.data, self.sd.ctypes.data, self.inp.ctypes.data,
                      self.kv_kp.ctypes.data, self.end.ctypes.data, self.ctrl.ctypes.data)
        self._fn = library().ifpc_sim_accel

    def plan(self, ps, vs, p1, v1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        inp = self.inp
        inp[0] = ps
        inp[1] = vs
        inp[2] = p1
        inp[3] = v1
        self._fn(*self._args)
        end = self.end.copy()
        return self.ctrl.copy(), end[0], end[1]
