"""The IFPC controller (runtime/c/ifpc.c) for any generated folder, through ctypes.

    ctl = Controller("generated/talos_rf")          # compiles once into the cache
    ctl.reset(theta0)
    ref = ctl.hold_reference()                      # a Reference that holds the current state
    res = ctl.tick(theta, dtheta, ref)              # TickResult: theta_ref, ddtheta_ref, tau, ...

The C library is compiled from runtime/c/*.c and the folder's src/*.c with
-DIFPC_PREFIX=<prefix> -DIFPC_PREFIX_UC=<PREFIX>, the prefix being the manifest's robot name: its
functions are the C symbols <prefix>_ifpc_tick, <prefix>_ifpc_init, ... (runtime/c/ifpc.h, "Names
and instances"), which Controller.lib (a RuntimeLibrary) reaches by their unprefixed names. The C
structs ifpc_gains_t, ifpc_ref_t, ifpc_out_t and ifpc_handover_t are written once, as X-macro field
lists in runtime/c/ifpc.h; the ctypes structs here are built at load time from what the library
reports of them (ifpc_layout: name, offset, size, element type and shape of every field), then
checked against the library's offsets and sizeof and against the fields of Gains, Reference,
TickResult and Handover, so a layout drift fails loudly.

At a support exchange (walking: the instance of the other foot takes over), export_handover writes
the memory of one controller re-expressed about the new support frame and import_handover loads it
into the other (ifpc_export and ifpc_import in ifpc.h have the math):

    h = ctl_right.export_handover(T_right_left)     # pose of the new support frame in the old one
    ctl_left.import_handover(h)
The enums of ifpc.h that the binding passes or reads (ifpc_status_t, ifpc_phase_t, ifpc_struct_t,
ifpc_type_t, ifpc_joint_set_t, ifpc_vector_t, ifpc_dim_t and the IFPC_FLAG_* bits) are mirrored
below as IntEnum / IntFlag (tests/runtime/test_c_runtime.py compares them with the header).
"""

from __future__ import annotations

import ctypes
import enum
import hashlib
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from ifpc.manifest import Manifest

from .build import build_shared, folder_hash
from .load import REALS, Model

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


class Struct(enum.IntEnum):
    """ifpc_struct_t: the public C structs, the selector of ifpc_sizeof and ifpc_layout."""

    STATE = 0  # ifpc_state_t (opaque: no fields listed)
    GAINS = 1  # ifpc_gains_t
    REF = 2    # ifpc_ref_t
    OUT = 3    # ifpc_out_t
    HANDOVER = 4  # ifpc_handover_t


class FieldType(enum.IntEnum):
    """ifpc_type_t: the element type of a struct field, as ifpc_layout reports it."""

    REAL = 0      # ifpc_real: double, or float for a float folder
    INT = 1       # int
    UNSIGNED = 2  # unsigned int


class JointSet(enum.IntEnum):
    """ifpc_joint_set_t: the joint index sets of ifpc_init, the selector of ifpc_joint_set."""

    SUPPORT = 0      # the support chain S -> B (eq. 19's theta_RF)
    SECOND_FOOT = 1  # the second foot's chain (empty without a second foot)
    POSTURE = 2      # the joints in no chain (joint-space posture PD)


class Vector(enum.IntEnum):
    """ifpc_vector_t: the model vectors compiled in, the selector of ifpc_model_vector."""

    THETA_MIN = 0  # lower joint limits
    THETA_MAX = 1  # upper joint limits
    POSTURE = 2    # the configured posture


class Dim(enum.IntEnum):
    """ifpc_dim_t: the model dimensions compiled in, the selector of ifpc_dim."""

    NJ = 0      # joints
    NT = 1      # rows of a wrench or twist
    NE = 2      # extremities
    PLANAR = 3  # 1 for a sagittal model


@dataclass(frozen=True)
class CField:
    """A field of a public C struct, as ifpc_layout reports it."""

    name: str
    offset: int               # bytes
    size: int                 # bytes
    type: FieldType
    shape: tuple[int, ...]    # () scalar, (n,) vector, (nr, nc) matrix (row-major; nr = max(ne, 1) extremities)


#: Python type of every int field of the C structs (any other scalar is a float, any array float64).
INT_FIELDS = {"integrate_measured": bool, "inertia_weighted": bool, "phase": Phase, "status": Status, "flags": Flag,
              "magic": int, "nj_max": int, "nj": int, "nt": int}
#: The members of the enum types of INT_FIELDS by int value, filled as met (_read_raw: an enum call per tick is slow).
_INT_VALUES: dict = {t: {} for t in set(INT_FIELDS.values()) if isinstance(t, type) and issubclass(t, enum.Enum)}
#: Matrix fields holding one 4 x 4 pose per extremity row (16 columns in C, (ne, 4, 4) in Python).
POSE_FIELDS = ("ext_pose",)


class RuntimeLibrary:
    """A compiled runtime instance (ctypes), its functions by their unprefixed names: `lib.ifpc_tick` is the C function
    `<prefix>_ifpc_tick` (runtime/c/ifpc.h, "Names and instances"); any other name is the library's own symbol
    (`lib.talos_rf_terms`). The ctypes function of a name is looked up once, so the argtypes set on it stay."""

    def __init__(self, path, prefix: str):
        self.cdll = ctypes.CDLL(str(path))
        self.prefix = prefix

    def symbol(self, name: str) -> str:
        """The C symbol of `name`: <prefix>_ifpc_... for a runtime function, else name itself."""
        return f"{self.prefix}_{name}" if name.startswith("ifpc_") else name

    def __getattr__(self, name: str):
        if name.startswith("__") or name in ("cdll", "prefix"):
            raise AttributeError(name)
        fn = getattr(self.cdll, self.symbol(name))
        setattr(self, name, fn)
        return fn


def c_layout(lib, which: Struct) -> list[CField]:
    """Every field of a public struct of a loaded IFPC library, in struct order (ifpc_layout)."""
    out, i = [], 0
    name, off, size, typ, shape = ctypes.c_char_p(), ctypes.c_size_t(), ctypes.c_size_t(), ctypes.c_int(), (ctypes.c_int * 2)()
    while lib.ifpc_layout(int(which), i, ctypes.byref(name), ctypes.byref(off), ctypes.byref(size), ctypes.byref(typ),
                          shape) == 0:
        out.append(CField(name.value.decode(), off.value, size.value, FieldType(typ.value), tuple(n for n in shape if n)))
        i += 1
    return out


def c_struct_type(name: str, layout: list[CField], real, sizeof: int) -> type:
    """The ctypes.Structure of a C struct built from its layout (ifpc_layout) with `real` (c_double or c_float)
    as ifpc_real; RuntimeError unless every field offset and size and the total size match the library's."""
    base = {FieldType.REAL: real, FieldType.INT: ctypes.c_int, FieldType.UNSIGNED: ctypes.c_uint}

    def ctype(f: CField):
        t = base[f.type]
        for n in reversed(f.shape):
            t = t * n
        return t

    T = type(name, (ctypes.Structure,), {"_fields_": [(f.name, ctype(f)) for f in layout]})
    got = [CField(f.name, getattr(T, f.name).offset, getattr(T, f.name).size, f.type, f.shape) for f in layout]
    if got != layout or ctypes.sizeof(T) != sizeof:
        diff = [(c, p) for c, p in zip(layout, got) if c != p]
        raise RuntimeError(f"ctypes {name} differs from the C layout (sizeof C {sizeof}, ctypes {ctypes.sizeof(T)}): "
                           f"(C, ctypes) {diff}")
    return T


class _CStruct:
    """One instance of a C struct and numpy views of its array fields."""

    def __init__(self, T: type, layout: list[CField]):
        self.c = T()
        self.layout = layout
        self.views = {f.name: np.ctypeslib.as_array(getattr(self.c, f.name)) for f in layout if f.shape}
        self.address = ctypes.addressof(self.c)
        #: the struct's bytes (a writable view: one copy loads a whole struct)
        self.raw = np.ctypeslib.as_array((ctypes.c_ubyte * ctypes.sizeof(T)).from_buffer(self.c))


class ControllerError(RuntimeError):
    """init or reset failed; .status holds the Status."""

    def __init__(self, status: int, what: str):
        self.status = Status(status)
        super().__init__(f"{what}: {self.status.name}")


@dataclass
class Reference:
    """The references of one tick, as the motion generator fills them (ifpc.runtime.references.controller_reference).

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
                    demanding tasks: ifpc.runtime.planning.plan_posture). The null-space term also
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


_new_tick_result = object.__new__
#: TickResult arrays Controller ticks make at once (what the simulation reads every tick); the others on first read
_EAGER_OUT = frozenset(("theta_ref", "dtheta_ref", "wrench", "ext_err", "base_err"))


class _LazyTickResult(TickResult):
    """A TickResult (the same fields and values) whose arrays outside _EAGER_OUT are views of the tick's copy of the
    output struct made on first read (``_lazy_fields``: that copy and (start, stop, shape) by field name)."""

    def __getattr__(self, name):
        lazy = self.__dict__.get("_lazy_fields")
        if lazy is not None:
            spec = lazy[1].get(name)
            if spec is not None:
                i, j, shape = spec
                v = lazy[0][i:j] if shape is None else lazy[0][i:j].reshape(shape)
                self.__dict__[name] = v
                return v
        raise AttributeError(f"'TickResult' object has no attribute {name!r}")

    def __repr__(self) -> str:  # TickResult's
        return "TickResult" + super().__repr__()[len(type(self).__qualname__):]

    def __reduce__(self):  # copied and pickled as a plain TickResult
        return _plain_tick_result, ({f.name: getattr(self, f.name) for f in fields(TickResult)},)


def _plain_tick_result(values: dict) -> TickResult:
    return TickResult(**values)

#: Handover fields of 6-row quantities (nt used rows); every other array holds joints (nj used).
HANDOVER_ROWS = ("h_prev", "int_h", "iii_err")


@dataclass
class Handover:
    """The memory a controller hands to the controller of the other foot at a support exchange (ifpc_handover_t;
    Controller.export_handover, Controller.import_handover). Joint arrays (nj,) in the folders' common joint order;
    6-row arrays (nt,) about the new support point, in its axes (ifpc_export in runtime/c/ifpc.h: h_lin' = R^T h_lin,
    h_ang' = R^T (h_ang - p x h_lin) for the pose (R, p) of the new support frame in the old one; the integrals
    likewise with their integrated linear rows)."""

    magic: int               # IFPC_HANDOVER_MAGIC: written by ifpc_export
    nj_max: int              # IFPC_HANDOVER_NJ of the exporter's build (the C arrays' capacity)
    nj: int
    nt: int
    phase: Phase             # of the exporter's last successful tick
    theta_meas: np.ndarray   # (nj,) theta of the last accepted measurement
    theta_ref: np.ndarray    # (nj,) references of the last successful tick (the next tick integrates from them)
    dtheta_ref: np.ndarray   # (nj,)
    ddtheta_ref: np.ndarray  # (nj,)
    tau: np.ndarray          # (nj,)
    h_prev: np.ndarray       # (nt,) measured h_S (eq. 4) of the last tick, transported
    int_h: np.ndarray        # (nt,) integral of the measured h_S since reset, transported (angular rows: eq. 5's)
    iii_err: np.ndarray      # (nt,) integral of iiQ_ref - iiQ since reset (eq. 20's third term), transported


def _phase(p) -> int:
    if isinstance(p, str):
        return int(Phase[p.upper()])
    return int(Phase(int(p)))


class Controller:
    """One IFPC controller instance (its own C memory) for a generated folder."""

    def __init__(self, folder, dt: float = DEFAULT_DT, gains: Gains | None = None, second_foot="auto"):
        self.folder = Path(folder).resolve()
        #: the folder's typed MANIFEST.json (ifpc.manifest.Manifest; ManifestError if missing or unreadable)
        self.manifest: Manifest = Manifest.load(self.folder)
        #: the folder's C real type, "double" or "float" (the runtime is then compiled with -DIFPC_REAL=float:
        #: every struct field is float, inputs are rounded to float32, outputs widened to float64)
        self.real: str = self.manifest.real
        self._creal, self._dtype = REALS[self.real]
        robot = self.manifest.robot
        self.name: str = robot.name
        self.nj: int = robot.nj
        self.nt: int = robot.nt
        self.ne: int = robot.ne
        self.planar: bool = robot.planar
        self.mass: float = robot.mass
        self.joint_names: list[str] = list(robot.joint_names)
        self.extremity_names: list[str] = [e.name for e in robot.extremities]
        self.extremity_joints: dict[str, list[int]] = {e.name: list(e.joints) for e in robot.extremities}
        self.dt = float(dt)
        self._model: Model | None = None

        self.library_path = self._build()
        #: the compiled instance: lib.ifpc_tick is the C function <name>_ifpc_tick
        self.lib = RuntimeLibrary(self.library_path, self.name)
        self._bind()
        self._layout = {s: c_layout(self.lib, s) for s in (Struct.GAINS, Struct.REF, Struct.OUT, Struct.HANDOVER)}
        types = {s: c_struct_type(f"ifpc_{s.name.lower()}_t", self._layout[s], self._creal, self.lib.ifpc_sizeof(int(s)))
                 for s in self._layout}
        self._check_fields()
        self._gains_t, self._ref_t, self._out_t = types[Struct.GAINS], types[Struct.REF], types[Struct.OUT]
        self._handover_t = types[Struct.HANDOVER]

        n_state = self.lib.ifpc_sizeof(int(Struct.STATE))
        self._state = (ctypes.c_double * ((n_state + 7) // 8))()
        self._gains_c = _CStruct(self._gains_t, self._layout[Struct.GAINS])   # the gains in use
        self._ref_c = _CStruct(self._ref_t, self._layout[Struct.REF])         # the reference of the next tick
        self._out_c = _CStruct(self._out_t, self._layout[Struct.OUT])         # the outputs of the last tick
        self._scratch_gains = _CStruct(self._gains_t, self._layout[Struct.GAINS])  # default_gains
        self._scratch_ref = _CStruct(self._ref_t, self._layout[Struct.REF])        # hold_reference
        self._handover_c = _CStruct(self._handover_t, self._layout[Struct.HANDOVER])  # export / import_handover

        # the tick's inputs copied into buffers of fixed address, the C function called with plain addresses
        self._tick_fn = self.lib.cdll[self.lib.symbol("ifpc_tick")]
        self._tick_fn.argtypes = [ctypes.c_void_p] * 7
        self._tick_fn.restype = ctypes.c_int
        self._in_theta = np.zeros(self.nj, dtype=self._dtype)
        self._in_dtheta = np.zeros(self.nj, dtype=self._dtype)
        self._in_pose = np.zeros(16, dtype=self._dtype)
        self._in_pose44 = self._in_pose.reshape(4, 4)
        self._out_fields = self._reader(self._out_c)
        self._out_split = None   # _tick_result: (the arrays made at once, the others by name)
        self._state_address = ctypes.addressof(self._state)
        self._in_addr = (self._in_theta.ctypes.data, self._in_dtheta.ctypes.data, self._in_pose.ctypes.data)
        self._nj_shape = (self.nj,)

        if second_foot == "auto":  # the config's second_foot, recorded in the manifest
            second_foot = self.manifest.robot.second_foot
        if isinstance(second_foot, str):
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
        L, vp, dp, ip = self.lib, ctypes.c_void_p, ctypes.POINTER(self._creal), ctypes.POINTER(ctypes.c_int)
        L.ifpc_sizeof.argtypes, L.ifpc_sizeof.restype = [ctypes.c_int], ctypes.c_size_t
        L.ifpc_layout.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(ctypes.c_char_p),
                                  ctypes.POINTER(ctypes.c_size_t), ctypes.POINTER(ctypes.c_size_t), ip, ip]
        L.ifpc_layout.restype = ctypes.c_int
        L.ifpc_dim.argtypes, L.ifpc_dim.restype = [ctypes.c_int], ctypes.c_int
        L.ifpc_model_vector.argtypes, L.ifpc_model_vector.restype = [ctypes.c_int, dp], ctypes.c_int
        L.ifpc_gains_default.argtypes, L.ifpc_gains_default.restype = [vp], None
        L.ifpc_init.argtypes, L.ifpc_init.restype = [vp, self._creal, ctypes.c_int], ctypes.c_int
        L.ifpc_reset.argtypes, L.ifpc_reset.restype = [vp, dp, dp], ctypes.c_int
        L.ifpc_ref_hold.argtypes, L.ifpc_ref_hold.restype = [vp, vp], None
        L.ifpc_tick.argtypes = [vp, vp, dp, dp, dp, vp, vp]
        L.ifpc_tick.restype = ctypes.c_int
        L.ifpc_joint_set.argtypes, L.ifpc_joint_set.restype = [vp, ctypes.c_int, ip], ctypes.c_int
        L.ifpc_export.argtypes, L.ifpc_export.restype = [vp, dp, vp], ctypes.c_int
        L.ifpc_import.argtypes, L.ifpc_import.restype = [vp, vp], ctypes.c_int
        dims = {d.name: L.ifpc_dim(int(d)) for d in Dim}
        want = {"NJ": self.nj, "NT": self.nt, "NE": self.ne, "PLANAR": int(self.planar)}
        if dims != want:
            raise RuntimeError(f"{self.library_path}: compiled dimensions {dims} differ from the manifest {want}")
        vecs = {}
        for which in Vector:
            v = np.zeros(self.nj, dtype=self._dtype)
            L.ifpc_model_vector(int(which), self._ptr(v))
            vecs[which] = v.astype(np.float64)
        #: lower and upper joint limits and the configured posture, from the generated header
        self.theta_min, self.theta_max, self.posture = vecs[Vector.THETA_MIN], vecs[Vector.THETA_MAX], vecs[Vector.POSTURE]

    def _check_fields(self) -> None:
        """The Python side of each C struct has exactly its fields (Gains, Reference, TickResult, Handover) and a type for
        each int."""
        for which, cls in ((Struct.GAINS, Gains), (Struct.REF, Reference), (Struct.OUT, TickResult),
                           (Struct.HANDOVER, Handover)):
            c_names = {f.name for f in self._layout[which]}
            py_names = {f.name for f in fields(cls)}
            if c_names != py_names:
                raise RuntimeError(f"{cls.__name__} and ifpc_{which.name.lower()}_t differ: only in C {sorted(c_names - py_names)}, "
                                   f"only in Python {sorted(py_names - c_names)}")
            untyped = [f.name for f in self._layout[which] if f.type != FieldType.REAL and f.name not in INT_FIELDS]
            if untyped or any(f.shape and f.type != FieldType.REAL for f in self._layout[which]):
                raise RuntimeError(f"ifpc_{which.name.lower()}_t: int fields without a Python type (INT_FIELDS) or int arrays: "
                                   f"{untyped or [f.name for f in self._layout[which] if f.shape]}")

    # -- C structs <-> Python values -----------------------------------------------
    def _read(self, s: _CStruct) -> dict:
        """Every field of a C struct as a Python value: arrays copied to float64 (extremity rows cut to ne,
        poses as 4 x 4), real scalars as float, int scalars as their INT_FIELDS type."""
        vals = {}
        for f in s.layout:
            if not f.shape:
                v = getattr(s.c, f.name)
                vals[f.name] = float(v) if f.type == FieldType.REAL else INT_FIELDS[f.name](v)
                continue
            a = np.array(s.views[f.name], dtype=float)
            if len(f.shape) == 2:
                a = a[: self.ne]
                if f.name in POSE_FIELDS:
                    a = a.reshape(self.ne, 4, 4)
            vals[f.name] = a
        return vals

    def _reader(self, s: _CStruct) -> tuple:
        """(ints, reals, arrays, real indices) of a struct for _read_raw: the int scalars (name, INT_FIELDS type),
        the real scalars (name, index) and the arrays (name, start, stop, shape: extremity rows cut to ne, poses
        4 x 4), indices in units of the real type (every real field is aligned to it), and the reals' indices as
        an array."""
        isz = np.dtype(self._dtype).itemsize
        ints, reals, arrays = [], [], []
        for f in s.layout:
            if f.type != FieldType.REAL:
                ints.append((f.name, INT_FIELDS[f.name]))
                continue
            if f.offset % isz:
                raise RuntimeError(f"ifpc_out_t.{f.name}: offset {f.offset} not aligned to the real type")
            i = f.offset // isz
            if not f.shape:
                reals.append((f.name, i))
                continue
            shape = f.shape
            if len(shape) == 2:
                shape = (self.ne, 4, 4) if f.name in POSE_FIELDS else (self.ne, shape[1])
            arrays.append((f.name, i, i + int(np.prod(shape)), shape if len(shape) > 1 else None))
        if s.raw.size % isz:
            raise RuntimeError("struct size not a multiple of the real type")
        return ints, reals, arrays, np.array([i for _, i in reals], dtype=np.intp)

    def _read_scalars(self, s: _CStruct, fields_: tuple, vals: dict) -> np.ndarray:
        """The int and real scalar fields of struct s into vals (as _read gives them); returns one copy of the
        struct's reals as float64, from which the array fields are views."""
        ints, reals, _, real_index = fields_
        c = s.c
        for name, typ in ints:
            v = getattr(c, name)
            memo = _INT_VALUES.get(typ)
            if memo is None:  # a plain int type
                vals[name] = typ(v)
                continue
            x = memo.get(v)
            if x is None:
                x = memo[v] = typ(v)
            vals[name] = x
        real = s.raw.copy().view(self._dtype)
        if real.dtype != np.float64:
            real = real.astype(np.float64)
        if reals:  # the real scalars in one gather: float(real[i]) each
            for (name, _), x in zip(reals, real[real_index].tolist()):
                vals[name] = x
        return real

    def _read_raw(self, s: _CStruct, fields_: tuple) -> dict:
        """What _read gives (the same values), from one copy of the struct's bytes."""
        vals = {}
        real = self._read_scalars(s, fields_, vals)
        for name, i, j, shape in fields_[2]:
            vals[name] = real[i:j] if shape is None else real[i:j].reshape(shape)
        return vals

    def _write(self, s: _CStruct, vals: dict, what: str, broadcast: bool) -> None:
        """Every field of a C struct from vals (name -> value): real scalars as float, int scalars as int; vectors
        broadcast (broadcast=True) or of exactly their length; matrices (ne, nc) or broadcast to it (poses (ne, 4, 4))."""
        for f in s.layout:
            x = vals[f.name]
            if not f.shape:
                setattr(s.c, f.name, float(x) if f.type == FieldType.REAL else int(x))
            elif len(f.shape) == 1:
                s.views[f.name][...] = (np.broadcast_to(np.asarray(x, dtype=float), f.shape) if broadcast
                                        else self._vec(x, f"{what}.{f.name}", f.shape[0]))
            elif self.ne:
                rows = (self.ne, f.shape[1])
                s.views[f.name][: self.ne] = (np.broadcast_to(np.asarray(x, dtype=float), rows) if broadcast
                                              else np.asarray(x, dtype=float).reshape(rows))

    # -- model / tables ----------------------------------------------------------
    @property
    def model(self) -> Model:
        """The folder's model functions (ifpc.runtime.load), compiled on first use."""
        if self._model is None:
            self._model = Model(self.folder)
        return self._model

    def _joint_set(self, which: JointSet) -> list[int]:
        idx = (ctypes.c_int * self.nj)()
        n = self.lib.ifpc_joint_set(self._state, int(which), idx)
        return list(idx[:n])

    @property
    def support_joints(self) -> list[int]:
        """theta indices of the support chain S -> B (eq. 19's theta_RF)."""
        return self._joint_set(JointSet.SUPPORT)

    @property
    def second_foot_joints(self) -> list[int]:
        """theta indices of the second foot's chain (empty without a second foot)."""
        return self._joint_set(JointSet.SECOND_FOOT)

    @property
    def posture_joints(self) -> list[int]:
        """theta indices of the joints in no chain (joint-space posture PD)."""
        return self._joint_set(JointSet.POSTURE)

    # -- gains -------------------------------------------------------------------
    def default_gains(self) -> Gains:
        """The C defaults (ifpc_gains_default)."""
        g = self._scratch_gains
        self.lib.ifpc_gains_default(ctypes.byref(g.c))
        return Gains(**self._read(g))

    @property
    def gains(self) -> Gains:
        """A copy of the gains in use; assign a Gains to change them."""
        return Gains(**self._read(self._gains_c))

    @gains.setter
    def gains(self, g: Gains) -> None:
        default = None
        for f in fields(g):
            if getattr(g, f.name) is None:  # not given (e.g. gains recorded before this field): the C default
                default = default or self.default_gains()
                g = replace(g, **{f.name: getattr(default, f.name)})
        vals = {f.name: getattr(g, f.name) for f in fields(g)}
        for f in self._gains_c.layout:
            if f.type != FieldType.REAL:
                vals[f.name] = int(bool(vals[f.name]))
        self._write(self._gains_c, vals, "gains", broadcast=True)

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
        r = self._scratch_ref
        self.lib.ifpc_ref_hold(self._state, ctypes.byref(r.c))
        return Reference(**self._read(r))

    # -- support exchange ----------------------------------------------------------
    def export_handover(self, pose=None) -> Handover:
        """The memory of this controller (ifpc_export) re-expressed about a new support frame, `pose` its 4 x 4 pose in
        the current support frame S (rotation and origin, S axes; None: S itself, a plain copy). The joint
        quantities and the phase are copied; the momentum of the last tick, its integral (eq. 5) and the integral of
        eq. 20's iiQ error are moved to the new support point and axes. ControllerError (NOT_READY before reset,
        BAD_INPUT for a pose that is not rigid or, planar, not a rotation about y)."""
        c = self._handover_c
        p = None
        if pose is not None:
            p = np.ascontiguousarray(pose, dtype=self._dtype)
            if p.shape not in ((4, 4), (16,)):
                raise ValueError(f"pose: expected a 4 x 4 matrix, got shape {p.shape}")
            p = p.reshape(16)
        rc = self.lib.ifpc_export(self._state, None if p is None else self._ptr(p), ctypes.byref(c.c))
        if rc != 0:
            raise ControllerError(rc, f"ifpc_export({self.name})")
        vals = self._read(c)
        for name in vals:
            if isinstance(vals[name], np.ndarray):
                vals[name] = vals[name][: vals["nt"] if name in HANDOVER_ROWS else vals["nj"]]
        return Handover(**vals)

    def import_handover(self, h: Handover) -> None:
        """Take over the memory h of the other foot's controller (ifpc_import; h from its export_handover about this
        controller's support frame): references, integrals and phase; the CoM, extremity poses and (double
        support) the second foot's contact pose are recomputed with this model at h.theta_meas. The controller is
        then ready, as after reset(). ControllerError (BAD_ARG for a handover of another nj or nt, or double support
        without a second foot, OUT_OF_LIMITS, ...); on an error the controller's memory is unchanged."""
        c = self._handover_c
        for f in c.layout:
            x = getattr(h, f.name)
            if not f.shape:
                setattr(c.c, f.name, int(x))
                continue
            x = np.asarray(x, dtype=float).ravel()
            if x.size > f.shape[0]:
                raise ValueError(f"handover.{f.name}: {x.size} values, the C struct holds {f.shape[0]}")
            c.views[f.name][...] = 0.0
            c.views[f.name][: x.size] = x
        rc = self.lib.ifpc_import(self._state, ctypes.byref(c.c))
        if rc != 0:
            raise ControllerError(rc, f"ifpc_import({self.name})")
        self._ready = True

    def _fill_ref(self, ref: Reference, phase) -> None:
        vals = {f.name: getattr(ref, f.name) for f in fields(ref)}
        vals["phase"] = _phase(ref.phase if phase is None else phase)
        self._write(self._ref_c, vals, "ref", broadcast=False)

    # -- tick --------------------------------------------------------------------
    def tick(self, theta, dtheta, ref: Reference, base_pose=None, phase=None) -> TickResult:
        """One control tick from the measured theta, dtheta (and optionally the measured 4x4 pose of B in S).

        phase, if given, overrides ref.phase. Returns a TickResult; never raises on a bad state
        (the status says what went wrong and the references hold the last valid ones).
        """
        if not self._ready:
            raise ControllerError(Status.NOT_READY, "tick before reset")
        self._inputs(theta, dtheta, base_pose)
        self._fill_ref(ref, phase)
        return self._run_tick(base_pose is not None)

    def reference_table(self, n: int) -> "ReferenceTable":
        """An empty table of ``n`` packed references (ifpc_ref_t rows) for tick_packed (e.g. every tick of a run,
        filled before it: ReferenceTable.fields)."""
        return ReferenceTable(self._ref_c, n, self.ne, np.dtype(self._dtype))

    def tick_packed(self, theta, dtheta, row: np.ndarray, base_pose=None) -> TickResult:
        """tick() with the reference given as one packed ifpc_ref_t row of a reference_table (``table.raw[k]``):
        loaded by one copy, the same C inputs as tick() with the Reference that row holds."""
        if not self._ready:
            raise ControllerError(Status.NOT_READY, "tick before reset")
        self._inputs(theta, dtheta, base_pose)
        self._ref_c.raw[...] = row
        return self._run_tick(base_pose is not None)

    def _inputs(self, theta, dtheta, base_pose) -> None:
        """theta, dtheta and base_pose into the input buffers (rounded to float32 for a float folder)."""
        if getattr(theta, "shape", None) != self._nj_shape and np.shape(theta) != self._nj_shape:
            raise ValueError(f"theta: expected shape ({self.nj},), got {np.shape(theta)}")
        if getattr(dtheta, "shape", None) != self._nj_shape and np.shape(dtheta) != self._nj_shape:
            raise ValueError(f"dtheta: expected shape ({self.nj},), got {np.shape(dtheta)}")
        self._in_theta[...] = theta
        self._in_dtheta[...] = dtheta
        if base_pose is not None:
            if getattr(base_pose, "shape", None) == (4, 4) or np.shape(base_pose) == (4, 4):
                self._in_pose44[...] = base_pose
            else:
                self._in_pose[...] = np.reshape(base_pose, 16)

    def _run_tick(self, with_pose: bool) -> TickResult:
        theta, dtheta, pose = self._in_addr
        self._tick_fn(self._state_address, self._gains_c.address, theta, dtheta, pose if with_pose else None,
                      self._ref_c.address, self._out_c.address)
        return self._tick_result()

    def _tick_result(self) -> "TickResult":
        """The TickResult of the output struct: _read_raw's values (one copy of the struct's bytes), set without
        TickResult's keyword call; the arrays a tick's caller reads first (_EAGER_OUT) made now, the others
        (views of the same copy) when first read."""
        arrays = self._out_fields[2]
        split = self._out_split
        if split is None:
            eager = tuple(a for a in arrays if a[0] in _EAGER_OUT)
            split = self._out_split = (eager, {name: (i, j, shape) for name, i, j, shape in arrays
                                               if name not in _EAGER_OUT})
        res = _new_tick_result(_LazyTickResult)
        vals = res.__dict__
        real = self._read_scalars(self._out_c, self._out_fields, vals)
        for name, i, j, shape in split[0]:
            vals[name] = real[i:j] if shape is None else real[i:j].reshape(shape)
        vals["_lazy_fields"] = (real, split[1])
        return res


class ReferenceTable:
    """Packed ifpc_ref_t rows (Controller.reference_table): ``raw`` (n, sizeof) bytes, one row per reference, and
    ``fields``: numpy views of every field across the rows (name -> (n, ...): Q, iQ, iiQ (n, nt), posture (n, nj),
    phase (n,) ints, ext_pose (n, ne, 4, 4), ext_vel, ext_acc (n, ne, nt)), in the C real type (assigning float64
    values rounds them as Controller.tick does). Rows start zero."""

    def __init__(self, proto: _CStruct, n: int, ne: int, real: np.dtype):
        size = proto.raw.size
        self.raw = np.zeros((n, size), dtype=np.uint8)
        self.fields = {}
        for f in proto.layout:
            dt = np.dtype({FieldType.REAL: real, FieldType.INT: np.intc, FieldType.UNSIGNED: np.uintc}[f.type])
            shape = f.shape
            if len(shape) == 2:  # the extremity rows in use (the C matrix has max(ne, 1) rows)
                shape = (ne, 4, 4) if f.name in POSE_FIELDS else (ne, shape[1])
            inner = np.empty(shape, dtype=dt).strides
            self.fields[f.name] = np.ndarray((n,) + shape, dtype=dt, buffer=self.raw, offset=f.offset,
                                             strides=(size,) + inner)

    def __len__(self) -> int:
        return self.raw.shape[0]
