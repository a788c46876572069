"""The simulation loop: every control period the controller reads the measured state and writes theta_ref.

    world = build_world(config, model.joint_names)          # ifpc.sim.world
    h = Harness(world, control_dt=0.005, frames={"hand": "hand"})
    h.reset(theta0)                                         # the only write of the state, before the run
    log = h.run(policy, duration=18.0)                      # policy(t, sample) -> Command

Angle mode as on HRP-2: the policy gives joint angle references (and optionally
their rates) every ``control_dt``; the physics runs at ``world.options.timestep``
(0.5 ms by default).  The reference written at tick k is the position to reach at
tick k + 1 (the controller integrates ``dtheta_k = dtheta_{k-1} + dt ddtheta_k``,
``theta_k = theta_{k-1} + dt dtheta_k``); between two ticks each joint's local servo
(a PD: position actuator with ``ctrl = target + kv/kp * velocity target``) tracks

* ``servo_interp="accel"`` (default): the controller's own acceleration
  ``(dtheta_k - dtheta_{k-1}) / dt`` held over the period, from where the target is
  (position ``theta_{k-1} - dt/2 dtheta_{k-1}``, velocity ``dtheta_{k-1}`` when the
  references are consistent; a smoothstep term absorbs any inconsistency, e.g. frozen
  references with a nonzero rate, so the target never jumps): position and
  velocity targets are continuous, the acceleration target is the controller's
  ``ddtheta_k`` (so a servo that tracks well produces the wrench the controller
  asked for, not a 200 Hz ripple), and the position target is the reference
  delayed by half a period (the semi-implicit integration's theta_k belongs to the
  end of the period, its velocity to the middle);
* ``"hermite"``: the cubic through (theta_{k-1}, dtheta_{k-1}) and (theta_k, dtheta_k)
  (continuous position and velocity, but an acceleration swinging between 4 and -2
  times ddtheta_k within each period);
* ``"linear"``: the line from theta_{k-1} to theta_k, velocity target dtheta_k;
* ``"hold"``: theta_k held for the period (zero-order hold), velocity target dtheta_k.

Without rates (``dtheta_ref=None``) the velocity target is the slope of the
position references.  The state is never written during a run; external pushes
(``Harness.pushes``, :class:`ifpc.sim.faults.PushSchedule`) are forces set before each
physics step.

No Python runs between the physics steps of a period: every tick the harness evaluates the
interpolation at the ends of the period's physics steps at once (numpy, one row per step) and
writes those servo controls into the MuJoCo actuator history buffers of the theta servos
(:func:`ifpc.sim.world.build_world` gives them ``nsample`` slots, zero-order hold), stamped so that
with the actuators' ``delay`` set to one control period step j reads row j; one
``mj_step(model, data, nstep=substeps - 1)`` with the sensors off (``mjDSBL_SENSOR``: nothing reads them
before the period's end, and they feed nothing) and one ``mj_step(model, data)`` with them on then run the
period (with pushes: the steps one by one, each after its push force is set), the same trajectory and
sensor readings to the bit as every step computing the sensors.  The accel interpolation of a period is
evaluated in C (:meth:`Harness._plan_accel`, ``ifpc_sim_accel``: the same operations on every element as
:meth:`Harness.servo_targets`, in one call).  The delay is set only while the harness steps, so
``mjData.ctrl`` drives the servos at any other time (``World.place``, ``mj_forward``); it holds the
last step's control after each period.  A world whose servos have no (or too short a) history
buffer, or ``Harness(ctrl_history=False)``, writes ``mjData.ctrl`` from Python before each step
instead, with the same controls (the same trajectory to the last bit).

Torque mode (``WorldOptions(mode="torque")``, :mod:`ifpc.sim.torque` for the torques): every tick
the harness writes ``Command.tau`` to the joint motors and the low-gain joint PD's target once,
both held over the period (zero-order hold, no Python between the physics steps).  The PD target
is the reference at the middle of the period, ``theta_k - h/2 dtheta_k`` (the mean of the
segment from theta_{k-1} to theta_k = theta_{k-1} + h dtheta_k), at velocity ``dtheta_k``.
MuJoCo clamps each joint's total actuator force (motor + PD) to its effort limit; the harness
counts what it would clamp at the tick's state: the log columns ``tau_sat`` (joints whose
``tau + kp (target - theta) + kv (dtheta_target - dtheta)`` exceeds its limit) and
``tau_max_ratio`` (max over the joints of that total over its limit), and ``Log.meta``
``tau_sat_ticks`` (ticks with a saturated joint) and ``tau_sat_joint_ticks`` (their sum).
With pushes the physics steps run one by one, each after its push force is set.

The loop itself runs with Python's cyclic garbage collector paused (restored after the run: the loop creates
no reference cycles, and a collection walking the run's references and log would stall a tick at random), and
:class:`Log` keeps each row as one tuple until its columns are read.

A :class:`Sample` is what one tick measures: the joint state and base pose the
controller is given (as a real robot's encoders and IMU would give them), the
ground wrench at RF from the contacts and from the ankle force/torque sensors,
ZMPs, CoM, extremity poses (in B, and in S), foot tilt and slip.
"""

from __future__ import annotations

import csv
import gc
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ifpc.sim import measure, native
from ifpc.sim.world import FrameError, World

__all__ = ["Harness", "Sample", "Command", "Log", "posture_hold"]


@dataclass
class Command:
    """What a policy writes at one tick: joint angle references (generated joint order), optional rates,
    the feed-forward joint torques of torque mode (ignored in angle mode), extra log columns (references,
    status), and ``stop`` to end the run."""

    theta_ref: np.ndarray
    dtheta_ref: np.ndarray | None = None
    tau: np.ndarray | None = None
    row: dict = field(default_factory=dict)
    stop: bool = False


@dataclass
class Sample:
    """What one control tick measures. World = S (the support sole frame where it started)."""

    t: float
    state: measure.State
    wrench: np.ndarray        # (6,) ground wrench from the contacts, about RF, S axes
    wrench_ft: np.ndarray     # (6,) the same from the ankle F/T sensors
    foot_wrenches: dict       # foot name -> (6,) contact wrench of that foot about RF
    zmp: np.ndarray           # (2,) from `wrench`, relative to RF
    zmp_ft: np.ndarray        # (2,)
    rf: np.ndarray            # (3,) RF (support sole frame origin) in S
    support_R: np.ndarray     # (3, 3) support sole orientation in S
    tilt_deg: float
    slip: float               # horizontal displacement of RF since the start, m
    feet: dict                # foot name -> (R, p) of its sole frame in S
    frames_B: dict            # extremity name -> 4x4 pose in B
    frames_S: dict            # extremity name -> 4x4 pose in S
    vel_B: dict               # extremity name -> (6,) (linear ; angular) velocity relative to B, B axes
    ncon: int
    fell: bool
    theta_servo: np.ndarray | None = None  # (nj,) the servos' position targets now (what they hold)


class Log:
    """Columns of per-tick values; ``add(row)`` appends (missing columns get NaN).

    Rows are kept as they come (one tuple of values per row while the rows keep the same keys, as a run's
    do) and turned into the columns on the first read of ``columns``: a row costs one tuple, not one list
    append per column."""

    def __init__(self):
        self._columns: dict[str, list] = {}
        self.n = 0
        self._keys = None   # the keys of the pending rows, in row order
        self._rows = []     # the pending rows' values (tuples, in _keys order)

    @property
    def columns(self) -> dict[str, list]:
        """Column name -> one value per row (in the order the columns first appeared)."""
        if self._rows:
            self._flush()
        return self._columns

    @columns.setter
    def columns(self, value: dict) -> None:
        self._keys, self._rows = None, []
        self._columns = value

    def add(self, row: Mapping):
        keys = tuple(row)
        if keys != self._keys:
            if self._rows:
                self._flush()
            self._keys = keys
        self._rows.append(tuple(row.values()))
        self.n += 1

    def _flush(self) -> None:
        """The pending rows into the columns: a column they lack gets NaN, a new one NaN for the rows before."""
        rows, cols, n = self._rows, self._columns, self.n
        n0 = n - len(rows)
        for k, vals in zip(self._keys, zip(*rows)):
            col = cols.get(k)
            if col is None:
                col = cols[k] = [math.nan] * n0
            col.extend(vals)
        for col in cols.values():
            if len(col) < n:
                col.extend([math.nan] * (n - len(col)))
        self._rows = []

    def array(self, name: str) -> np.ndarray:
        return np.asarray(self.columns[name], dtype=float)

    def __contains__(self, name: str) -> bool:
        return name in self.columns

    def __getitem__(self, name: str) -> np.ndarray:
        return self.array(name)

    def write_csv(self, path) -> None:
        """log.csv: a header row of the column names, then one row per tick; numbers as ``%.9g``,
        booleans and integers as integers, strings (status, phase) as they are, NaN as ``nan``."""
        names = list(self.columns)
        cols = [self.columns[n] for n in names]
        with open(path, "w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(names)
            w.writerows([_fmt(c[i]) for c in cols] for i in range(self.n))


def _fmt(v) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, (bool, np.bool_)):
        return str(int(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return f"{float(v):.9g}"


_new_object = object.__new__


def _finite(x: np.ndarray) -> bool:
    """np.isfinite(x).all() for a 1-D float array, by one product: x . 0 is 0 unless some x is NaN or infinite."""
    z = _ZEROS.get(x.shape[0])
    if z is None:
        z = _ZEROS[x.shape[0]] = np.zeros(x.shape[0])
    return x.dot(z) == 0.0


_ZEROS: dict = {}


def _frame_id(model, name):
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    if bid >= 0:
        return mujoco.mjtObj.mjOBJ_BODY, bid
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
    if sid >= 0:
        return mujoco.mjtObj.mjOBJ_SITE, sid
    raise FrameError(f"robot model has no body or site named {name!r}")


class Harness:
    """Runs a policy on a :class:`World` at a fixed control period."""

    def __init__(self, world: World, *, control_dt: float = 0.005, frames: Mapping[str, str] | None = None,
                 servo_interp: str = "accel", fall_height: float = 0.6, fall_tilt_deg: float = 45.0,
                 ctrl_history: bool = True):
        if servo_interp not in ("accel", "hermite", "linear", "hold"):
            raise ValueError(f"servo_interp must be 'accel', 'hermite', 'linear' or 'hold', got {servo_interp!r}")
        self.world = world
        self.control_dt = float(control_dt)
        ts = world.model.opt.timestep
        self.substeps = int(round(self.control_dt / ts))
        if self.substeps < 1 or abs(self.substeps * ts - self.control_dt) > 1e-9:
            raise ValueError(f"control_dt {control_dt} is not a multiple of the physics timestep {ts}")
        self.servo_interp = servo_interp
        self.frames = {n: _frame_id(world.model, f) for n, f in (frames or {}).items()}
        self.fall_height = fall_height
        self.fall_tilt_deg = fall_tilt_deg
        self._theta_ref = None      # reference of this period (to reach at its end)
        self._dtheta_ref = None
        self._theta_prev = None     # reference of the previous period (the target now)
        self._dtheta_prev = None
        self._seg = None            # a segment was commanded since reset
        self._seg_start = None      # (position, velocity) servo target at the start of the segment
        self.rf0 = None
        self.com0 = None
        self.torque = world.mode == "torque"
        self._tau = np.zeros(world.nj)  # torque mode: the motor torques of this period
        # angle mode: the ends of the physics steps of a period (a column: one row per step), then the period's end
        self._taus = np.append(ts * np.arange(1, self.substeps + 1), self.control_dt).reshape(-1, 1)
        self._taus_factors = None
        self._kv_kp = None          # (kv, kp, kv / kp) of the world's servos
        self._end = None            # (position, velocity) servo targets at the end of the current period
        self._ctrl = None           # (substeps, nj) servo controls of the current period's physics steps
        self._accel = None          # _plan_accel: its ifpc.sim.native.Accel (the step times' factors, the servos' kv/kp)
        self._adv_views = None      # advance: (model, data, the servos' actuator_delay and ctrl views)
        self._sensor_skip = None    # (model, whether its sensors may skip a period's first steps, model.opt)
        self._native_plan = None    # sample: (frames, its ifpc.sim.native plan, the feet's and frames' names)
        self._history = None if self.torque or not ctrl_history else _CtrlHistory.of(world, self.substeps)
        act = [int(a) for a in np.asarray(world.theta_act).ravel()]
        self._act_slice = (slice(act[0], act[0] + len(act)) if act and act == list(range(act[0], act[0] + len(act)))
                           else world.theta_act)
        #: external forces applied every physics step (an :class:`ifpc.sim.faults.PushSchedule`), or None
        self.pushes = None

    # -- state ----------------------------------------------------------------------
    def reset(self, theta0) -> None:
        """Place the robot (the only write of the state, before a run)."""
        self.world.place(theta0)
        self._theta_ref = np.asarray(theta0, dtype=float).copy()
        self._dtheta_ref = np.zeros_like(self._theta_ref)
        self._theta_prev = self._theta_ref.copy()
        self._dtheta_prev = self._dtheta_ref.copy()
        self._seg = None
        self._seg_start = (self._theta_ref.copy(), self._dtheta_ref.copy())
        self._tau = np.zeros_like(self._theta_ref)
        self._end = self.servo_targets(self.control_dt)
        self._ctrl = None
        d = self.world.data
        self.rf0 = d.site_xpos[self.world.support.site].copy()
        self.com0 = d.subtree_com[self.world.root_body].copy()

    @property
    def time(self) -> float:
        return float(self.world.data.time)

    def sample(self) -> Sample:
        """What the sensors read now: one call of the C measurement (:mod:`ifpc.sim.native`), the sample's arrays
        views of its fresh output."""
        w, d = self.world, self.world.data
        p = self._native_plan
        if p is None or p[0] is not self.frames or p[1].model is not w.model:
            p = self._native_plan = (self.frames, native.plan(w, self.frames), [f.name for f in w.feet], list(self.frames))
        plan, feet_names, frame_names = p[1], p[2], p[3]
        out = native.sample(w, plan)
        st = measure.state_of(plan, out)
        h = plan.head
        rf = out[h["rf"]]
        R_s = out[h["support_R"]].reshape(3, 3)
        wrench, wrench_ft = out[h["wrench"]], out[h["wrench_ft"]]
        foot_w, feet = {}, {}
        for k, name in enumerate(feet_names):
            foot_w[name] = plan.foot(out, k, "wrench")
            feet[name] = (plan.foot(out, k, "R").reshape(3, 3), plan.foot(out, k, "p"))
        frames_B, frames_S, vel_B = {}, {}, {}
        for k, name in enumerate(frame_names):
            frames_S[name] = plan.frame(out, k, "T_S").reshape(4, 4)
            frames_B[name] = plan.frame(out, k, "T_B").reshape(4, 4)
            vel_B[name] = plan.frame(out, k, "vel_B")
        tilt, base_tilt = measure._tilts(float(R_s[2, 2]), float(st.base_pose[2, 2]))   # measure.tilt_deg of each
        fell = bool(st.com[2] < self.fall_height * self.com0[2] or base_tilt > self.fall_tilt_deg)
        e = (rf - self.rf0)[:2]
        # Sample(t=..., ...) with every field set as __init__ sets them, without the keyword call
        out_s = _new_object(Sample)
        out_s.__dict__.update(
            t=float(d.time), state=st, wrench=wrench, wrench_ft=wrench_ft, foot_wrenches=foot_w,
            zmp=measure._zmp_of(wrench.tolist()), zmp_ft=measure._zmp_of(wrench_ft.tolist()), rf=rf, support_R=R_s,
            tilt_deg=tilt, slip=math.sqrt(e.dot(e)), feet=feet, frames_B=frames_B, frames_S=frames_S,  # np.linalg.norm
            vel_B=vel_B, ncon=int(d.ncon), fell=fell,
            theta_servo=None if self._end is None else self._end[0].copy())
        return out_s

    # -- actuation --------------------------------------------------------------------
    def command(self, theta_ref, dtheta_ref=None) -> None:
        """Set the servo references for the coming control period."""
        theta_ref = np.asarray(theta_ref, dtype=float)
        if theta_ref.shape != (self.world.nj,):
            raise ValueError(f"theta_ref: expected shape ({self.world.nj},), got {theta_ref.shape}")
        if not _finite(theta_ref):
            raise FloatingPointError("theta_ref is not finite")
        if self._seg is not None:  # where the servo target is now: the end of the last segment
            self._seg_start = self._end
        self._theta_prev, self._dtheta_prev = self._theta_ref, self._dtheta_ref
        self._theta_ref = theta_ref.copy()
        if dtheta_ref is None:
            self._dtheta_ref = (self._theta_ref - self._theta_prev) / self.control_dt
        else:
            self._dtheta_ref = np.asarray(dtheta_ref, dtype=float).copy()
        self._seg = True
        if self.torque:
            self._end = self.servo_targets(self.control_dt)
        else:
            self._plan()

    def _plan(self) -> None:
        """Angle mode: the period's servo targets at once (at the end of each physics step, and at the period's
        end) and the servos' controls ``target + kv/kp * velocity target`` of its physics steps."""
        w = self.world
        ratio = self._kv_kp
        if ratio is None or ratio[0] is not w.kv or ratio[1] is not w.kp:
            ratio = self._kv_kp = (w.kv, w.kp, w.kv / w.kp)
        n = self.substeps
        if self.servo_interp == "accel":
            self._plan_accel(ratio[2])
            return
        pos, vel = self.servo_targets(self._taus)
        self._end = (pos[n], vel[n])
        self._ctrl = pos[:n] + ratio[2] * vel[:n]

    def _plan_accel(self, kv_kp) -> None:
        """_plan of the accel interpolation in C (:class:`ifpc.sim.native.Accel`): servo_targets(self._taus) with
        the same operations on every element (the same numbers to the bit)."""
        acc = self._accel
        if acc is None or acc.source is not kv_kp:
            smooth, dsmooth = self._factors(self._taus)   # (k, 1) each
            acc = self._accel = native.Accel(self._taus, smooth, dsmooth, kv_kp)
        ps, vs = self._seg_start
        self._ctrl, pos, vel = acc.plan(ps, vs, self._theta_ref, self._dtheta_ref)
        self._end = (pos, vel)

    def set_torque(self, tau) -> None:
        """Set the motor torques for the coming control period (torque mode)."""
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.world.nj,):
            raise ValueError(f"tau: expected shape ({self.world.nj},), got {tau.shape}")
        if not np.all(np.isfinite(tau)):
            raise FloatingPointError("tau is not finite")
        self._tau = tau.copy()

    def servo_targets(self, tau) -> tuple[np.ndarray, np.ndarray]:
        """(position, velocity) servo targets at ``tau`` s into the current control period: (nj,) arrays for a
        float ``tau``, (k, nj) for a column of k times (shape (k, 1)), row i at ``tau[i, 0]``."""
        p0, v0, p1, v1 = self._theta_prev, self._dtheta_prev, self._theta_ref, self._dtheta_ref
        h = self.control_dt
        if self.torque:  # the low-gain PD holds the middle of the period
            return p1 - 0.5 * h * v1, v1
        if self.servo_interp in ("hold", "linear"):  # velocity target dtheta_k (a row per time for an array tau)
            v = v1 if np.ndim(tau) == 0 else np.broadcast_to(v1, np.broadcast_shapes(np.shape(tau), v1.shape))
            if self.servo_interp == "hold":
                return (p1 if np.ndim(tau) == 0 else np.broadcast_to(p1, v.shape)), v
            return p0 + (p1 - p0) * (tau / h), v
        if self.servo_interp == "accel":
            # constant acceleration from where the target is, plus a smoothstep correction that
            # lands on theta_k - h/2 dtheta_k (zero when the references are consistent)
            ps, vs = self._seg_start
            a = (v1 - vs) / h
            half_a = 0.5 * a
            end = p1 - 0.5 * h * v1
            corr = end - (ps + vs * h + half_a * h * h)
            smooth, dsmooth = self._factors(tau)
            return (ps + vs * tau + half_a * tau * tau + corr * smooth,
                    vs + a * tau + corr * dsmooth / h)
        h00, h10, h01, h11, d00, d10, d01, d11 = self._factors(tau)
        pos = h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1
        vel = (d00 * p0 + d01 * p1) / h + d10 * v0 + d11 * v1
        return pos, vel

    def _factors(self, tau) -> tuple:
        """The factors of the accel or hermite interpolation that depend on ``tau`` only (kept for the
        period's step times, evaluated every tick)."""
        cached = self._taus_factors
        if tau is self._taus and cached is not None and cached[0] == self.servo_interp:
            return cached[1]
        s = tau / self.control_dt
        if self.servo_interp == "accel":  # smoothstep 3 s^2 - 2 s^3 and its derivative in s
            f = (3 * s * s - 2 * s**3, 6 * s - 6 * s * s)
        else:  # cubic Hermite basis and its derivatives in s
            f = (2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2,
                 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s)
        if tau is self._taus:
            self._taus_factors = (self.servo_interp, f)
        return f

    def saturation(self, theta_ref, dtheta_ref, tau) -> tuple[int, float]:
        """Torque mode: (joints whose total actuator torque at the current state, ``tau`` plus the PD on the
        period's target, exceeds its effort limit; the max over the joints of that total over its limit)."""
        w, d = self.world, self.world.data
        v = np.asarray(dtheta_ref, dtype=float)
        pos = np.asarray(theta_ref, dtype=float) - 0.5 * self.control_dt * v
        total = tau + w.kp * (pos - d.qpos[w.theta_qadr]) + w.kv * (v - d.qvel[w.theta_dadr])
        limit = np.where(total >= 0.0, w.effort[:, 1], -w.effort[:, 0])
        ratio = np.abs(total) / limit
        return int(np.count_nonzero(ratio > 1.0)), float(np.max(ratio, initial=0.0))

    def advance(self) -> None:
        """Run the physics over one control period with the servos tracking the references."""
        if self.torque:
            self._advance_torque()
            return
        w, m, d = self.world, self.world.model, self.world.data
        if self._ctrl is None:  # no command since reset: the targets stay where they are
            self._plan()
        ctrl, act, hist = self._ctrl, w.theta_act, self._history
        if hist is None:  # Python writes each physics step's control
            for j in range(self.substeps):
                d.ctrl[act] = ctrl[j]
                if self.pushes is not None:
                    self.pushes.apply(d)
                mujoco.mj_step(m, d)
            return
        act = self._act_slice  # the servos' actuators (a slice when they are consecutive)
        hist.load(d, ctrl)
        views = self._adv_views
        if views is None or views[0] is not m or views[1] is not d:
            # views of the servos' delays and controls (kept: a slice of a model or data array is a view)
            views = self._adv_views = ((m, d, m.actuator_delay[act], d.ctrl[act]) if isinstance(act, slice)
                                       else (m, d, None, None))
        delay, dctrl = views[2], views[3]
        if delay is None:
            m.actuator_delay[act] = hist.delay
        else:
            delay[...] = hist.delay
        try:
            self._step_period(m, d)
        finally:
            if delay is None:
                m.actuator_delay[act] = 0.0
                d.ctrl[act] = ctrl[-1]
            else:
                delay[...] = 0.0
                dctrl[...] = ctrl[-1]

    def _advance_torque(self) -> None:
        """One control period of torque mode: motor torques and PD target held (zero-order hold)."""
        w, m, d = self.world, self.world.model, self.world.data
        pos, vel = self.servo_targets(0.0)
        d.ctrl[w.theta_act] = pos + w.kv / w.kp * vel
        d.ctrl[w.motor_act] = self._tau
        self._step_period(m, d)

    def _step_period(self, m, d) -> None:
        """The period's physics steps (each after its push force is set, with pushes), the sensors evaluated only
        in the last one: sensordata is read only after the period, and no sensor feeds the dynamics, so the
        trajectory and the sensor readings are those of every step computing them (_sensor_skip says when)."""
        n = self.substeps
        skip = self._sensor_skip
        if skip is None or skip[0] is not m:
            skip = self._sensor_skip = (m, _sensors_skippable(m), m.opt)
        opt = skip[2] if skip[1] and n > 1 else None
        flags = 0
        if opt is not None:
            flags = opt.disableflags
            if flags & _DSBL_SENSOR:  # already off: nothing to skip
                opt = None
        if self.pushes is None:
            if opt is None:
                mujoco.mj_step(m, d, nstep=n)
                return
            opt.disableflags = flags | _DSBL_SENSOR
            try:
                mujoco.mj_step(m, d, nstep=n - 1)
            finally:
                opt.disableflags = flags
            mujoco.mj_step(m, d)
            return
        for j in range(n):
            self.pushes.apply(d)
            if opt is None or j == n - 1:
                mujoco.mj_step(m, d)
                continue
            opt.disableflags = flags | _DSBL_SENSOR
            try:
                mujoco.mj_step(m, d)
            finally:
                opt.disableflags = flags

    # -- loop -------------------------------------------------------------------------
    def run(self, policy: Callable[[float, Sample], Command], duration: float, *,
            log_sample: Callable[[Sample], dict] | None = None, progress: bool | str = False,
            stop_on_fall: bool = True) -> Log:
        """Tick the policy every control period for ``duration`` s; one log row per tick.

        Each row has ``t``, the default measured columns (:func:`default_columns`,
        or ``log_sample(sample)``) and the policy's ``Command.row``.  The run stops
        early if the robot falls (``stop_on_fall``), a policy asks to, or the state
        stops being finite; ``Log.meta`` tells why.
        """
        log = Log()
        n = int(round(duration / self.control_dt))
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=n, desc=progress if isinstance(progress, str) else "sim", unit="tick",
                       leave=False, dynamic_ncols=True, mininterval=0.5)
        t0 = self.time
        wall0 = time.perf_counter()
        meta = {"fell": False, "t_fall": None, "stopped": None, "ticks": 0}
        if self.torque:
            meta["tau_sat_ticks"] = meta["tau_sat_joint_ticks"] = 0
        # no cyclic garbage collection in the loop: it allocates no reference cycles, and a collection walking
        # the run's references and log (tens of thousands of objects) would stall ticks at random
        gc_was_enabled = gc.isenabled()
        gc.disable()
        try:
            for k in range(n + 1):
                s = self.sample()
                t = s.t - t0
                row = {"t": t}
                if log_sample:
                    row.update(log_sample(s))
                else:
                    _default_columns(row, s, self.world)
                if s.fell and not meta["fell"]:
                    meta["fell"], meta["t_fall"] = True, t
                cmd = policy(t, s)
                row.update(cmd.row)
                if self.torque:
                    self._check_torque(cmd, row, meta)
                log.add(row)
                meta["ticks"] = k + 1
                if (s.fell and stop_on_fall) or cmd.stop or k == n:
                    if cmd.stop:
                        meta["stopped"] = "policy"
                    elif s.fell:
                        meta["stopped"] = "fell"
                    break
                self.command(cmd.theta_ref, cmd.dtheta_ref)
                if self.torque:
                    self.set_torque(cmd.tau)
                self.advance()
                if not _finite(self.world.data.qpos):
                    meta["fell"], meta["t_fall"], meta["stopped"] = True, t, "diverged"
                    break
                if bar is not None:
                    bar.update(1)
        finally:
            if gc_was_enabled:
                gc.enable()
            if bar is not None:
                bar.close()
        meta["wall_time"] = time.perf_counter() - wall0
        meta["sim_time"] = self.time - t0
        log.meta = meta
        return log

    def _check_torque(self, cmd: Command, row: dict, meta: dict) -> None:
        """Torque mode: the command has torques; its saturation goes to the row (tau_sat, tau_max_ratio) and meta."""
        if cmd.tau is None:
            raise ValueError("torque mode: the policy's Command has no tau (feed-forward joint torques)")
        dtheta_ref = cmd.dtheta_ref
        if dtheta_ref is None:  # as command() will take it: the slope of the references
            dtheta_ref = (np.asarray(cmd.theta_ref, dtype=float) - self._theta_ref) / self.control_dt
        n, ratio = self.saturation(cmd.theta_ref, dtheta_ref, np.asarray(cmd.tau, dtype=float))
        row["tau_sat"], row["tau_max_ratio"] = n, ratio
        meta["tau_sat_ticks"] += int(n > 0)
        meta["tau_sat_joint_ticks"] += n


_DSBL_SENSOR = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)


def _sensors_skippable(m) -> bool:
    """Whether a period's steps but the last may run with the sensors off (mjDSBL_SENSOR) for the same trajectory
    and readings: sensors without a history buffer, delay or plugin (a stateless reading of the step's state)."""
    if m.nsensor == 0 or m.nplugin:
        return False
    hist = getattr(m, "sensor_history", None)
    if hist is not None and np.any(np.asarray(hist)[:, 0]):
        return False
    delay = getattr(m, "sensor_delay", None)
    return not (delay is not None and np.any(delay))


def _row_pieces(rows: list) -> list:
    """``rows`` (the control row of each slot) as (slots, rows) pieces: a slice of slots holding consecutive rows
    (a slice of them), or holding one row (its index) each."""
    pieces, p, n = [], 0, len(rows)
    while p < n:
        r, q = rows[p], p + 1
        if q < n and rows[q] == r + 1:
            while q < n and rows[q] == rows[q - 1] + 1:
                q += 1
            pieces.append((slice(p, q), slice(r, r + q - p)))
        else:
            while q < n and rows[q] == r:
                q += 1
            pieces.append((slice(p, q), r))
        p = q
    return pieces


class _CtrlHistory:
    """The theta servos' MuJoCo actuator history buffers (``nsample`` >= the substeps, zero-order hold), loaded
    with a control period's servo controls so that one ``mj_step(m, d, nstep)`` applies control row j at step j.

    A buffer is ``[user, cursor, times (nsample), values (nsample)]``, a ring whose newest sample is at
    ``cursor``; each step first reads the sample at ``time - delay`` (the latest whose timestamp is not after
    it) and then writes ``ctrl`` stamped ``time`` over the oldest.  With ``delay`` one control period, the period
    starting at t0 and ``ts`` the timestep, the ring is filled oldest first with the rows' timestamps
    ``t0 - delay + (j - 1/2) ts`` (half a step before step j reads, so no rounding of ``time`` picks a
    neighbour), after ``nsample - substeps`` older copies of row 0: step j overwrites slot j of the ring
    order, never a row still to be read."""

    def __init__(self, model, act: np.ndarray, nsample: int, substeps: int):
        ts = model.opt.timestep
        self.n, self.delay = nsample, substeps * ts
        self.adr = np.asarray(model.actuator_historyadr[act], dtype=np.intp)
        k = np.arange(nsample)
        self.offsets = (k - (nsample - substeps) - 0.5) * ts - self.delay
        self.rows = np.maximum(k - (nsample - substeps), 0)
        self._slots = {}  # cursor -> (timestamp indices, value indices), (nj, nsample) each, in ring order
        self._cursor = int(self.adr[0] + 1)
        self._views = None  # (data, the block, its timestamps (nj, nsample), its values transposed) for load
        self._ring = {}     # cursor -> (timestamp offsets in slot order, _row_pieces of the control rows)
        # the buffers one after the other (as MuJoCo lays them out): one block of rows, filled by slices
        width = 2 + 2 * nsample
        self._block = (slice(int(self.adr[0]), int(self.adr[0]) + width * self.adr.size), (self.adr.size, width)) \
            if np.array_equal(self.adr, self.adr[0] + width * np.arange(self.adr.size)) else None

    @classmethod
    def of(cls, world: World, substeps: int):
        """The history of ``world``'s theta servos, or None when a servo has none or one shorter than ``substeps``."""
        m, act = world.model, np.asarray(world.theta_act, dtype=int)
        if act.size == 0 or np.any(m.actuator_historyadr[act] < 0):
            return None
        n = m.actuator_history[act]
        if np.any(n[:, 0] != n[0, 0]) or n[0, 0] < substeps or np.any(n[:, 1] != 0) or np.any(m.actuator_delay[act]):
            return None
        return cls(m, act, int(n[0, 0]), substeps)

    def load(self, d, ctrl: np.ndarray) -> None:
        """Fill the buffers for the period starting now with ``ctrl`` (substeps, nj): step j applies ``ctrl[j]``."""
        if self._block is not None:
            # the block's timestamps and values as views (kept per MjData: its arrays do not move), and per cursor
            # the ring order in slot order: slot p holds ring entry (p - s) mod n, s = the oldest slot
            views = self._views
            if views is None or views[0] is not d:
                n = self.n
                blk = d.history[self._block[0]].reshape(self._block[1])
                views = self._views = (d, blk, blk[:, 2:2 + n], blk[:, 2 + n:].T)
            _, blk, times, vals_T = views
            c = int(blk[0, 1])  # the servos step together: one cursor
            ring = self._ring.get(c)
            if ring is None:
                j = (np.arange(self.n) - (c + 1) % self.n) % self.n
                ring = self._ring[c] = (self.offsets[j], _row_pieces(self.rows[j].tolist()))
            np.add(d.time, ring[0], out=times)
            for slots, rows in ring[1]:  # vals_T[p] = ctrl[rows in slot order][p], by a few slices
                vals_T[slots] = ctrl[rows]
            return
        h = d.history
        c = int(h[self._cursor])  # the servos step together: one cursor
        idx = self._slots.get(c)
        if idx is None:
            ring = self.adr.reshape(-1, 1) + 2 + (c + 1 + np.arange(self.n)) % self.n  # oldest first
            idx = self._slots[c] = (ring, ring + self.n)
        h[idx[0]] = d.time + self.offsets
        h[idx[1]] = ctrl.T[:, self.rows]


def default_columns(s: Sample, world: World) -> dict:
    """The measured columns every run logs (planar: x, z and pitch only)."""
    return _default_columns({}, s, world)


def _default_columns(row: dict, s: Sample, world: World) -> dict:
    """default_columns added to ``row`` (returned)."""
    cx, cy, cz = s.state.com.tolist()
    row["com_x"] = cx
    row["com_z"] = cz
    fx, fy, fz, tx, ty, tz = s.wrench.tolist()
    gx, gy, gz, ux, uy, uz = s.wrench_ft.tolist()
    (zx, zy), (zfx, zfy) = s.zmp.tolist(), s.zmp_ft.tolist()
    if world.planar:
        row.update(fx=fx, fz=fz, ty=ty, fx_ft=gx, fz_ft=gz, ty_ft=uy, zmp_x=zx, zmp_x_ft=zfx)
    else:
        row["com_y"] = cy
        row.update(fx=fx, fy=fy, fz=fz, tx=tx, ty=ty, tz=tz, fx_ft=gx, fy_ft=gy, fz_ft=gz, tx_ft=ux, ty_ft=uy, tz_ft=uz,
                   zmp_x=zx, zmp_y=zy, zmp_x_ft=zfx, zmp_y_ft=zfy)
        for name, fw in s.foot_wrenches.items():
            row[f"fz_{name}"] = float(fw[2])
    rx, ry, rz = s.rf.tolist()
    row.update(foot_tilt_deg=s.tilt_deg, foot_slip=s.slip, rf_x=rx, rf_y=ry, rf_z=rz, ncon=s.ncon, fell=int(s.fell))
    return row


def posture_hold(theta0) -> Callable[[float, Sample], Command]:
    """The simplest policy: hold ``theta0`` with the joint servos (joint-space PD posture hold)."""
    theta0 = np.asarray(theta0, dtype=float).copy()

    def policy(t, s):
        return Command(theta0)

    return policy
