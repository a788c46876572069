"""The IFPC controller (runtime/c/ifpc.c) for any generated folder, through ctypes.

    ctl = Controller("generated/talos_rf")          # compiles once into the cache
    ctl.reset(theta0)
    ref = ctl.hold_reference()                      # a Reference that holds the current state
    res = ctl.tick(theta, dtheta, ref)              # TickResult: theta_ref, ddtheta_ref, tau, ...

The C library is compiled from runtime/c/*.c and the folder's src/*.c with
-DIFPC_PREFIX=<prefix> -DIFPC_PREFIX_UC=<PREFIX>; the ctypes structs mirror ifpc_gains_t,
ifpc_ref_t and ifpc_out_t from the manifest dimensions and are checked field by field
against the offsets the library reports (ifpc_layout), so a layout drift fails loudly.
"""

from __future__ import annotations

import ctypes
import enum
import hashlib
import json
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from .load import REALS, Model, build_shared, folder_hash

RUNTIME_C = Path(__file__).resolve().parent / "c"
DEFAULT_DT = 0.005


class Status(enum.IntEnum):
    """ifpc_status_t: >= 0 the references were updated, < 0 they were left unchanged."""

    OK = 0             # D21 ddtheta + vC2 = uF holds
    DAMPED = 1         # D21_RF (or the double-support system) ill-conditioned: damped solution
    BAD_INPUT = -1     # NaN/Inf in the inputs or references, or a reference pose that is not rigid
    OUT_OF_LIMITS = -2 # measured theta outside the joint limits (+- limit_tol)
    BAD_ARG = -3       # invalid argument: phase, gains, double support without a second foot
    NOT_READY = -4     # init / reset missing
    NUMERIC = -5       # a solve failed or produced NaN/Inf
    BAD_MODEL = -6     # the generated model does not fit the controller


class Flag(enum.IntFlag):
    """Bits of TickResult.flags."""

    NONE = 0
    SUPPORT_DAMPED = 1  # the support-leg solve was damped (status DAMPED)
    EXT_DAMPED = 2      # an extremity Jacobian was ill-conditioned: its task tracked approximately
    REF_LIMIT = 4       # theta_ref outside the joint limits (not clamped)
    PHASE_SWITCH = 8    # the support phase changed on this tick


class Phase(enum.IntEnum):
    """Support phase of a tick."""

    SINGLE = 0  # on the support foot S only
    DOUBLE = 1  # the second foot is on the ground too (section 3.3)


class ControllerError(RuntimeError):
    """init or reset failed; .status holds the Status."""

    def __init__(self, status: int, what: str):
        self.status = Status(status)
        super().__init__(f"{what}: {self.status.name}")


@dataclass
class Reference:
    """The references of one tick, as the motion generator (ifpc.runtime.motion) fills them.

    Frames: S is the support-foot frame (inertial, origin RF, z up, x forward); B is the base.
    Rows of wrenches, momenta and twists: nt = 6 (x y z rx ry rz), or nt = 3 in the sagittal
    plane (x z pitch). SI units, angles in rad.

    Inertial forces, all about RF in S axes (eqs. 3-5):
      Q    (nt,)  desired inertial wrench Q_RF^inertial = dh_S/dt: (m_T ddr_G ; r_G x m_T ddr_G + dL_G),
                  N and N m. The desired ground wrench is Q + g2 (TickResult.wrench).
      iQ   (nt,)  desired momentum h_S = (m_T dr_G ; r_G x m_T dr_G + L_G) (eq. 4), N s and N m s.
      iiQ  (nt,)  eq. 5: linear rows m_T r_G (kg m); angular rows the integral of the angular rows
                  of h_S from the last reset() to now (N m s^2). The controller integrates the
                  measured angular momentum from reset() (trapezoidal rule, starting at 0), so the
                  generator's integral must also start at 0 at reset() time.
                  The third integral of eq. 20 is kept by the controller (TickResult.iiiQ_err).
    Free extremities, index e in Controller.extremity_names (ignored for the second foot in
    double support, whose chain then follows the closed-chain constraint):
      ext_pose (ne, 4, 4)  pose of each extremity frame in B (homogeneous, rigid).
                           Planar models: a rotation about y (pitch), positions in x and z.
      ext_vel  (ne, nt)    twist of the extremity relative to B, in B axes:
                           (velocity of its origin ; angular velocity), m/s and rad/s.
      ext_acc  (ne, nt)    its time derivative (acceleration of the origin ; angular acceleration).
                           The orientation error is log(R_ref R^T) in B axes.
    posture  (nj,)  joint posture reference: the target of the joints in no chain (head, ...)
                    and of the null-space term of redundant chains, rad or m (a planned one for
                    demanding tasks: ifpc.runtime.motion.plan_posture). The null-space term also
                    keeps chain joints out of their limits (Gains.kL_p, limit_band, limit_weight).
    phase    Phase.SINGLE or Phase.DOUBLE (or "single" / "double").
    """

    Q: np.ndarray
    iQ: np.ndarray
    iiQ: np.ndarray
    ext_pose: np.ndarray
    ext_vel: np.ndarray
    ext_acc: np.ndarray
    posture: np.ndarray
    phase: Phase = Phase.SINGLE

    def copy(self) -> "Reference":
        return Reference(**{f.name: (np.array(getattr(self, f.name), dtype=float) if f.name != "phase" else self.phase)
                            for f in fields(self)})


@dataclass
class Gains:
    """Gains (diagonal matrices as vectors) and options; Controller.default_gains() gives the C defaults.

    kF_v, kF_p, kF_i (nt,)  eq. 20 on iQ, iiQ and the integral of iiQ errors (1/s, 1/s^2, 1/s^3).
    kP_v, kP_p (ne, nt)     eq. 17 per extremity and row (1/s, 1/s^2).
    kJ_v, kJ_p (nj,)        joint posture PD (posture joints and null space) (1/s, 1/s^2).
    kC_p (nt,)              double support: drift correction of the second foot's pose, S rows (1/s).
    rcond_support, rcond_ext  rcond thresholds below which the solves are damped.
    limit_tol               tolerance on the measured joint limits.
    integrate_measured      integrate theta_ref from the measured state instead of the previous references.
    kL_p, limit_band (nj,), limit_weight
                            joint-limit avoidance in the null space of redundant extremity groups: inside the
                            band of width limit_band (rad or m; 0 = off) next to a limit, a push kL_p (1/s^2)
                            times the depth into the band, and a weight up to 1 + limit_weight in the
                            minimum-norm inverse. None: the C defaults (bands of 10 % of each joint's range).
    armature (nj,), inertia_weighted
                            the minimum-norm inverse of redundant groups in the metric D11 + diag(armature)
                            (least kinetic energy; armature: the joints' reflected rotor inertia, kg m^2)
                            instead of the plain joint metric. None: the C defaults (0.1 kg m^2, True).
    """

    kF_v: np.ndarray
    kF_p: np.ndarray
    kF_i: np.ndarray
    kP_v: np.ndarray
    kP_p: np.ndarray
    kJ_v: np.ndarray
    kJ_p: np.ndarray
    kC_p: np.ndarray
    rcond_support: float
    rcond_ext: float
    limit_tol: float
    integrate_measured: bool = False
    kL_p: np.ndarray | None = None
    limit_band: np.ndarray | None = None
    limit_weight: float | None = None
    armature: np.ndarray | None = None
    inertia_weighted: bool | None = None

    def copy(self) -> "Gains":
        return Gains(**{f.name: (np.array(getattr(self, f.name), dtype=float)
                                 if isinstance(getattr(self, f.name), np.ndarray) else getattr(self, f.name))
                        for f in fields(self)})


@dataclass
class TickResult:
    """Outputs of one tick (arrays are copies). On an error status the references are the last valid ones."""

    status: Status
    flags: Flag
    theta_ref: np.ndarray    # (nj,) joint angle references for the next period
    dtheta_ref: np.ndarray   # (nj,)
    ddtheta_ref: np.ndarray  # (nj,) joint accelerations of this tick
    tau: np.ndarray          # (nj,) torque mode, eq. 13: D11 ddtheta_ref + vC1 + g1
    uF: np.ndarray           # (nt,) commanded inertial wrench, eq. 20
    wrench: np.ndarray       # (nt,) desired ground wrench about RF, uF + g2
    wrench_pred: np.ndarray  # (nt,) D21 ddtheta_ref + vC2 + g2 (equals wrench unless DAMPED)
    iQ: np.ndarray           # (nt,) measured h_S
    iiQ: np.ndarray          # (nt,) measured eq. 5 term
    iiiQ_err: np.ndarray     # (nt,) integral of iiQ_ref - iiQ
    ext_err: np.ndarray      # (ne, nt) pose error of each extremity, B axes
    closure_vel: np.ndarray  # (nt,) double support: second foot twist in S, B axes (0 when the constraint holds)
    base_err: np.ndarray     # (nt,) measured minus kinematic base pose, S axes (0 without base_pose)
    rcond_support: float
    rcond_ext: float

    @property
    def ok(self) -> bool:
        """True when the references were updated (status OK or DAMPED)."""
        return self.status >= 0


def _phase(p) -> int:
    if isinstance(p, str):
        return int(Phase[p.upper()])
    return int(Phase(int(p)))


class Controller:
    """One IFPC controller instance (its own C memory) for a generated folder."""

    def __init__(self, folder, dt: float = DEFAULT_DT, gains: Gains | None = None, second_foot="auto"):
        self.folder = Path(folder).resolve()
        manifest_path = self.folder / "MANIFEST.json"
        if not manifest_path.is_file():
            raise FileNotFoundError(f"{self.folder}: no MANIFEST.json (not a folder written by `ifpc derive`)")
        self.manifest = json.loads(manifest_path.read_text())
        #: the folder's C real type, "double" or "float" (the runtime is then compiled with -DIFPC_REAL=float:
        #: every struct field is float, inputs are rounded to float32, outputs widened to float64)
        self.real: str = self.manifest.get("real", "double")
        if self.real not in REALS:
            raise ValueError(f"{self.folder}: unknown real type {self.real!r} in MANIFEST.json (expected double or float)")
        self._creal, self._dtype = REALS[self.real]
        robot = self.manifest["robot"]
        self.name: str = robot["name"]
        self.nj: int = robot["nj"]
        self.nt: int = robot["nt"]
        self.ne: int = robot["ne"]
        self.planar: bool = robot["planar"]
        self.mass: float = robot["mass"]
        self.joint_names: list[str] = list(robot["joint_names"])
        self.extremity_names: list[str] = [e["name"] for e in robot["extremities"]]
        self.extremity_joints: dict[str, list[int]] = {e["name"]: list(e["joints"]) for e in robot["extremities"]}
        self.dt = float(dt)
        self._model: Model | None = None

        self.library_path = self._build()
        self.lib = ctypes.CDLL(str(self.library_path))
        self._bind()
        self._gains_t, self._ref_t, self._out_t = self._struct_types()
        self._check_layout()

        n_state = self.lib.ifpc_sizeof(0)
        self._state = (ctypes.c_double * ((n_state + 7) // 8))()
        self._gains_c = self._gains_t()
        self._ref_c = self._ref_t()
        self._out_c = self._out_t()
        self._views = {s: {f[0]: np.ctypeslib.as_array(getattr(obj, f[0])) for f in obj._fields_
                           if f[1] not in (ctypes.c_int, ctypes.c_uint, ctypes.c_double, ctypes.c_float)}
                       for s, obj in (("gains", self._gains_c), ("ref", self._ref_c), ("out", self._out_c))}

        if second_foot == "auto":
            feet = [i for i, n in enumerate(self.extremity_names) if "foot" in n.lower()]
            second_foot = feet[0] if len(feet) == 1 else None
        elif isinstance(second_foot, str):
            second_foot = self.extremity_names.index(second_foot)
        self.second_foot: int | None = second_foot
        rc = self.lib.ifpc_init(self._state, self.dt, -1 if second_foot is None else int(second_foot))
        if rc != 0:
            raise ControllerError(rc, f"ifpc_init({self.name})")
        self.gains = gains if gains is not None else self.default_gains()
        self._ready = False

    # -- build -------------------------------------------------------------------
    def _build(self) -> Path:
        extra = (f"-DIFPC_PREFIX={self.name}", f"-DIFPC_PREFIX_UC={self.name.upper()}")
        if self.real == "float":
            extra += ("-DIFPC_REAL=float",)
        runtime_sources = sorted(RUNTIME_C.glob("*.c"))
        h = hashlib.sha256(folder_hash(self.folder, extra).encode())
        for p in sorted(RUNTIME_C.glob("*.[ch]")):
            h.update(p.name.encode())
            h.update(p.read_bytes())
        sources = runtime_sources + sorted((self.folder / "src").glob("*.c"))
        return build_shared(sources, [self.folder / "include", RUNTIME_C], f"ifpc_ctl_{self.name}", h.hexdigest()[:24], extra)

    def _bind(self) -> None:
        L, vp, dp = self.lib, ctypes.c_void_p, ctypes.POINTER(self._creal)
        L.ifpc_sizeof.argtypes, L.ifpc_sizeof.restype = [ctypes.c_int], ctypes.c_size_t
        L.ifpc_layout.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(ctypes.c_char_p),
                                  ctypes.POINTER(ctypes.c_size_t), ctypes.POINTER(ctypes.c_size_t)]
        L.ifpc_layout.restype = ctypes.c_int
        L.ifpc_dim.argtypes, L.ifpc_dim.restype = [ctypes.c_int], ctypes.c_int
        L.ifpc_model_vector.argtypes, L.ifpc_model_vector.restype = [ctypes.c_int, dp], ctypes.c_int
        L.ifpc_gains_default.argtypes, L.ifpc_gains_default.restype = [vp], None
        L.ifpc_init.argtypes, L.ifpc_init.restype = [vp, self._creal, ctypes.c_int], ctypes.c_int
        L.ifpc_reset.argtypes, L.ifpc_reset.restype = [vp, dp, dp], ctypes.c_int
        L.ifpc_ref_hold.argtypes, L.ifpc_ref_hold.restype = [vp, vp], None
        L.ifpc_tick.argtypes = [vp, vp, dp, dp, dp, vp, vp]
        L.ifpc_tick.restype = ctypes.c_int
        L.ifpc_joint_set.argtypes, L.ifpc_joint_set.restype = [vp, ctypes.c_int, ctypes.POINTER(ctypes.c_int)], ctypes.c_int
        L.ifpc_status_str.argtypes, L.ifpc_status_str.restype = [ctypes.c_int], ctypes.c_char_p
        dims = [L.ifpc_dim(i) for i in range(4)]
        if dims != [self.nj, self.nt, self.ne, int(self.planar)]:
            raise RuntimeError(f"{self.library_path}: compiled dimensions {dims} differ from the manifest")
        vecs = []
        for i in range(3):
            v = np.zeros(self.nj, dtype=self._dtype)
            L.ifpc_model_vector(i, self._ptr(v))
            vecs.append(v.astype(np.float64))
        #: lower and upper joint limits and the configured posture, from the generated header
        self.theta_min, self.theta_max, self.posture = vecs

    def _struct_types(self):
        nj, nt, ne1 = self.nj, self.nt, max(self.ne, 1)
        d = self._creal

        class GainsT(ctypes.Structure):
            _fields_ = [("kF_v", d * nt), ("kF_p", d * nt), ("kF_i", d * nt),
                        ("kP_v", (d * nt) * ne1), ("kP_p", (d * nt) * ne1),
                        ("kJ_v", d * nj), ("kJ_p", d * nj), ("kC_p", d * nt),
                        ("rcond_support", d), ("rcond_ext", d), ("limit_tol", d), ("integrate_measured", ctypes.c_int),
                        ("kL_p", d * nj), ("limit_band", d * nj), ("limit_weight", d), ("armature", d * nj),
                        ("inertia_weighted", ctypes.c_int)]

        class RefT(ctypes.Structure):
            _fields_ = [("phase", ctypes.c_int), ("Q", d * nt), ("iQ", d * nt), ("iiQ", d * nt),
                        ("ext_pose", (d * 16) * ne1), ("ext_vel", (d * nt) * ne1), ("ext_acc", (d * nt) * ne1),
                        ("posture", d * nj)]

        class OutT(ctypes.Structure):
            _fields_ = [("status", ctypes.c_int), ("flags", ctypes.c_uint), ("rcond_support", d), ("rcond_ext", d),
                        ("theta_ref", d * nj), ("dtheta_ref", d * nj), ("ddtheta_ref", d * nj), ("tau", d * nj),
                        ("uF", d * nt), ("wrench", d * nt), ("wrench_pred", d * nt),
                        ("iQ", d * nt), ("iiQ", d * nt), ("iiiQ_err", d * nt),
                        ("ext_err", (d * nt) * ne1), ("closure_vel", d * nt), ("base_err", d * nt)]

        return GainsT, RefT, OutT

    def _check_layout(self) -> None:
        for which, T in ((1, self._gains_t), (2, self._ref_t), (3, self._out_t)):
            c_fields = []
            i = 0
            name, off, size = ctypes.c_char_p(), ctypes.c_size_t(), ctypes.c_size_t()
            while self.lib.ifpc_layout(which, i, ctypes.byref(name), ctypes.byref(off), ctypes.byref(size)) == 0:
                c_fields.append((name.value.decode(), off.value, size.value))
                i += 1
            py_fields = [(n, getattr(T, n).offset, getattr(T, n).size) for n, _ in T._fields_]
            if c_fields != py_fields or ctypes.sizeof(T) != self.lib.ifpc_sizeof(which):
                raise RuntimeError(f"ctypes mirror of {T.__name__} differs from the C layout:\n C {c_fields}\n Py {py_fields}")

    # -- model / tables ----------------------------------------------------------
    @property
    def model(self) -> Model:
        """The folder's model functions (ifpc.runtime.load), compiled on first use."""
        if self._model is None:
            self._model = Model(self.folder)
        return self._model

    def _joint_set(self, which: int) -> list[int]:
        idx = (ctypes.c_int * self.nj)()
        n = self.lib.ifpc_joint_set(self._state, which, idx)
        return list(idx[:n])

    @property
    def support_joints(self) -> list[int]:
        """theta indices of the support chain S -> B (eq. 19's theta_RF)."""
        return self._joint_set(0)

    @property
    def second_foot_joints(self) -> list[int]:
        """theta indices of the second foot's chain (empty without a second foot)."""
        return self._joint_set(1)

    @property
    def posture_joints(self) -> list[int]:
        """theta indices of the joints in no chain (joint-space posture PD)."""
        return self._joint_set(2)

    # -- gains -------------------------------------------------------------------
    def default_gains(self) -> Gains:
        g = self._gains_t()
        self.lib.ifpc_gains_default(ctypes.byref(g))
        return self._gains_from_c(g)

    def _gains_from_c(self, g) -> Gains:
        ne = max(self.ne, 1)
        a = lambda n: np.array(np.ctypeslib.as_array(getattr(g, n)), dtype=float)
        return Gains(kF_v=a("kF_v"), kF_p=a("kF_p"), kF_i=a("kF_i"),
                     kP_v=a("kP_v").reshape(ne, self.nt)[: self.ne], kP_p=a("kP_p").reshape(ne, self.nt)[: self.ne],
                     kJ_v=a("kJ_v"), kJ_p=a("kJ_p"), kC_p=a("kC_p"),
                     rcond_support=g.rcond_support, rcond_ext=g.rcond_ext, limit_tol=g.limit_tol,
                     integrate_measured=bool(g.integrate_measured), kL_p=a("kL_p"), limit_band=a("limit_band"),
                     limit_weight=g.limit_weight, armature=a("armature"), inertia_weighted=bool(g.inertia_weighted))

    @property
    def gains(self) -> Gains:
        """A copy of the gains in use; assign a Gains to change them."""
        return self._gains_from_c(self._gains_c)

    @gains.setter
    def gains(self, g: Gains) -> None:
        v = self._views["gains"]
        default = None
        for n in ("kL_p", "limit_band", "limit_weight", "armature", "inertia_weighted"):
            if getattr(g, n) is None:  # not given (e.g. gains recorded before these fields): the C default
                default = default or self.default_gains()
                g = replace(g, **{n: getattr(default, n)})
        for n in ("kF_v", "kF_p", "kF_i", "kJ_v", "kJ_p", "kC_p", "kL_p", "limit_band", "armature"):
            v[n][...] = np.broadcast_to(np.asarray(getattr(g, n), dtype=float), v[n].shape)
        for n in ("kP_v", "kP_p"):
            v[n][: self.ne] = np.broadcast_to(np.asarray(getattr(g, n), dtype=float), (self.ne, self.nt))
        self._gains_c.rcond_support = float(g.rcond_support)
        self._gains_c.rcond_ext = float(g.rcond_ext)
        self._gains_c.limit_tol = float(g.limit_tol)
        self._gains_c.integrate_measured = int(bool(g.integrate_measured))
        self._gains_c.limit_weight = float(g.limit_weight)
        self._gains_c.inertia_weighted = int(bool(g.inertia_weighted))

    # -- memory ------------------------------------------------------------------
    def _vec(self, x, what: str, n: int | None = None) -> np.ndarray:
        n = self.nj if n is None else n
        a = np.ascontiguousarray(x, dtype=self._dtype)  # float folders: rounded to float32
        if a.shape != (n,):
            raise ValueError(f"{what}: expected shape ({n},), got {a.shape}")
        return a

    def _ptr(self, a: np.ndarray):
        assert a.dtype == self._dtype and a.flags.c_contiguous
        return a.ctypes.data_as(ctypes.POINTER(self._creal))

    def reset(self, theta0, dtheta0=None) -> None:
        """Restart the memory at (theta0, dtheta0): references = state, integrals = 0, single support."""
        t = self._vec(theta0, "theta0")
        d = None if dtheta0 is None else self._vec(dtheta0, "dtheta0")
        rc = self.lib.ifpc_reset(self._state, self._ptr(t), None if d is None else self._ptr(d))
        if rc != 0:
            raise ControllerError(rc, "ifpc_reset")
        self._ready = True

    def snapshot(self) -> bytes:
        """The whole C memory (ifpc_state_t has no pointers), for restore()."""
        return bytes(self._state)

    def restore(self, snap: bytes) -> None:
        ctypes.memmove(self._state, snap, len(snap))

    def hold_reference(self) -> Reference:
        """A Reference holding the last evaluated state (after reset or a tick): extremities at their
        current pose with zero velocity, zero momentum, iiQ = measured, posture = measured theta."""
        r = self._ref_t()
        self.lib.ifpc_ref_hold(self._state, ctypes.byref(r))
        return self._ref_from_c(r)

    def _ref_from_c(self, r) -> Reference:
        ne1 = max(self.ne, 1)
        a = lambda n: np.array(np.ctypeslib.as_array(getattr(r, n)), dtype=float)
        return Reference(Q=a("Q"), iQ=a("iQ"), iiQ=a("iiQ"),
                         ext_pose=a("ext_pose").reshape(ne1, 4, 4)[: self.ne],
                         ext_vel=a("ext_vel").reshape(ne1, self.nt)[: self.ne],
                         ext_acc=a("ext_acc").reshape(ne1, self.nt)[: self.ne],
                         posture=a("posture"), phase=Phase(r.phase))

    def _fill_ref(self, ref: Reference, phase) -> None:
        v = self._views["ref"]
        self._ref_c.phase = _phase(ref.phase if phase is None else phase)
        for n in ("Q", "iQ", "iiQ"):
            v[n][...] = self._vec(getattr(ref, n), f"ref.{n}", self.nt)
        v["posture"][...] = self._vec(ref.posture, "ref.posture")
        if self.ne:
            v["ext_pose"][: self.ne] = np.asarray(ref.ext_pose, dtype=float).reshape(self.ne, 16)
            v["ext_vel"][: self.ne] = np.asarray(ref.ext_vel, dtype=float).reshape(self.ne, self.nt)
            v["ext_acc"][: self.ne] = np.asarray(ref.ext_acc, dtype=float).reshape(self.ne, self.nt)

    # -- tick --------------------------------------------------------------------
    def tick(self, theta, dtheta, ref: Reference, base_pose=None, phase=None) -> TickResult:
        """One control tick from the measured theta, dtheta (and optionally the measured 4x4 pose of B in S).

        phase, if given, overrides ref.phase. Returns a TickResult; never raises on a bad state
        (the status says what went wrong and the references hold the last valid ones).
        """
        if not self._ready:
            raise ControllerError(Status.NOT_READY, "tick before reset")
        t = self._vec(theta, "theta")
        d = self._vec(dtheta, "dtheta")
        self._fill_ref(ref, phase)
        bp = None
        if base_pose is not None:
            bp = np.ascontiguousarray(base_pose, dtype=self._dtype).reshape(16)
        self.lib.ifpc_tick(self._state, ctypes.byref(self._gains_c), self._ptr(t), self._ptr(d),
                           None if bp is None else self._ptr(bp), ctypes.byref(self._ref_c), ctypes.byref(self._out_c))
        o, v = self._out_c, self._views["out"]
        c = lambda n: np.array(v[n], dtype=float)
        ne1 = max(self.ne, 1)
        return TickResult(status=Status(o.status), flags=Flag(o.flags),
                          theta_ref=c("theta_ref"), dtheta_ref=c("dtheta_ref"), ddtheta_ref=c("ddtheta_ref"), tau=c("tau"),
                          uF=c("uF"), wrench=c("wrench"), wrench_pred=c("wrench_pred"),
                          iQ=c("iQ"), iiQ=c("iiQ"), iiiQ_err=c("iiiQ_err"),
                          ext_err=c("ext_err").reshape(ne1, self.nt)[: self.ne],
                          closure_vel=c("closure_vel"), base_err=c("base_err"),
                          rcond_support=o.rcond_support, rcond_ext=o.rcond_ext)

    def status_str(self, status: int) -> str:
        return self.lib.ifpc_status_str(int(status)).decode()
