"""Faults injected into the simulated robot (``ifpc sim --push/--mass-error/--com-error/--delay/--noise/--seed``).

The controller's generated model is never touched: every fault makes the simulated robot, or
what its sensors tell the controller, differ from what the controller assumes.

* **push** ``Push(force, t, duration)``: an external force ``f`` (N, world = S axes) on the
  base body B at its centre of mass (MuJoCo ``xfrc_applied``) during scenario time
  ``[t, t + duration)``: a physics step of length ``h`` starting at ``tau`` carries the force
  when its midpoint ``tau + h/2`` lies in that interval, so the impulse is ``f duration``
  exactly when ``t`` and ``duration`` are multiples of ``h`` (0.5 ms). Scenario time is 0
  when the controller starts (after the settling).
* **mass error** ``F``: every link's mass and rotational inertia scaled by ``1 + F`` (F > -1);
  the rotor armature (reflected motor inertia) and the servo gains are the hardware's and stay.
* **CoM error** ``DX``: the base link's centre of mass moved by ``DX`` m along the base
  link's x axis (forward), its inertia about the CoM unchanged.
* **encoder noise** ``sigma``: the angle the controller reads for joint i at tick k is
  ``y_k = theta_k + n_k``, ``n_k ~ N(0, sigma^2)`` independent per joint and tick; the joint
  rate it is given is derived from the encoders as a robot without tachometers derives it, the
  backward difference of consecutive readings over the control period ``dt`` (unfiltered):
  ``dy_k = (y_k - y_{k-1}) / dt``, ``dy_0 = 0`` (the robot starts at rest). Its noise has the
  standard deviation ``sqrt(2) sigma / dt`` (283 sigma at 5 ms). The base pose and twist (IMU)
  are left exact.
* **delay** ``K``: the whole measurement (angles, rates, base pose and twist) taken at tick k is
  what the controller gets at tick k + K; for the first K ticks it gets the tick-0 measurement.
  Noise is drawn when the measurement is taken, then delayed.
* **seed** ``N``: the seed of the one random generator (``numpy.random.default_rng(N)``) that
  draws the encoder noise, the only random draw of a run.
"""

from __future__ import annotations

import math
import re
from collections import deque
from dataclasses import asdict, dataclass, replace

import numpy as np

__all__ = ["Push", "Faults", "parse_push", "perturb_model", "PushSchedule", "Sensors", "PUSH_SYNTAX",
           "VELOCITY_RULE"]

PUSH_SYNTAX = "FX,FY,FZ@T[:D]"
#: how the controller's joint rates are derived from noisy encoders (help, metrics.json, report.md)
VELOCITY_RULE = ("backward difference of consecutive noisy encoder readings over the control period, "
                 "(y_k - y_(k-1)) / dt, unfiltered; 0 at t = 0")

_NUM = r"\s*([-+]?[^,@:\s]+)\s*"
_PUSH = re.compile(rf"^{_NUM},{_NUM},{_NUM}@{_NUM}(?::{_NUM})?$")


@dataclass(frozen=True)
class Push:
    """A force ``force`` (N, world axes) on the base body from scenario time ``t`` for ``duration`` s."""

    force: tuple[float, float, float]
    t: float
    duration: float = 0.1

    def __post_init__(self):
        f = tuple(float(v) for v in self.force)
        if len(f) != 3 or not all(math.isfinite(v) for v in f):
            raise ValueError(f"push force must be 3 finite numbers, got {self.force}")
        if not (math.isfinite(self.t) and self.t >= 0):
            raise ValueError(f"push time must be a non-negative number of seconds, got {self.t}")
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"push duration must be a positive number of seconds, got {self.duration}")
        object.__setattr__(self, "force", f)

    @property
    def impulse(self) -> float:
        """|force| duration, N s."""
        return float(np.linalg.norm(self.force)) * self.duration

    def __str__(self) -> str:
        return f"{','.join(f'{v:g}' for v in self.force)}@{self.t:g}:{self.duration:g}"


def parse_push(text: str) -> Push:
    """``FX,FY,FZ@T[:D]`` -> :class:`Push`; a ValueError with one line saying what is wrong."""
    m = _PUSH.match(text)
    if m is None:
        raise ValueError(f"must be {PUSH_SYNTAX} (force in N, world axes; start and duration in s), got {text!r}")
    vals = []
    for name, g in zip(("FX", "FY", "FZ", "T", "D"), m.groups()):
        if g is None:
            continue
        try:
            v = float(g)
        except ValueError:
            raise ValueError(f"{name} must be a number in {PUSH_SYNTAX}, got {g!r} in {text!r}") from None
        if not math.isfinite(v):
            raise ValueError(f"{name} must be a finite number in {PUSH_SYNTAX}, got {g!r} in {text!r}")
        vals.append(v)
    if vals[3] < 0:
        raise ValueError(f"T must be a non-negative number of seconds in {PUSH_SYNTAX}, got {vals[3]:g} in {text!r}")
    if len(vals) == 5 and vals[4] <= 0:
        raise ValueError(f"D must be a positive number of seconds in {PUSH_SYNTAX}, got {vals[4]:g} in {text!r}")
    return Push(tuple(vals[:3]), vals[3], *vals[4:])


@dataclass(frozen=True)
class Faults:
    """The fault settings of one run (the defaults: none)."""

    pushes: tuple[Push, ...] = ()
    mass_error: float = 0.0
    com_error: float = 0.0
    delay: int = 0
    noise: float = 0.0
    seed: int = 0

    def __post_init__(self):
        object.__setattr__(self, "pushes", tuple(self.pushes))
        if not (math.isfinite(self.mass_error) and self.mass_error > -1):
            raise ValueError(f"--mass-error must be a finite number > -1, got {self.mass_error}")
        if not math.isfinite(self.com_error):
            raise ValueError(f"--com-error must be a finite number, got {self.com_error}")
        if int(self.delay) != self.delay or self.delay < 0:
            raise ValueError(f"--delay must be a non-negative integer, got {self.delay}")
        if not (math.isfinite(self.noise) and self.noise >= 0):
            raise ValueError(f"--noise must be a non-negative number, got {self.noise}")
        if int(self.seed) != self.seed or not 0 <= self.seed < 2**32:
            raise ValueError(f"--seed must be an integer in [0, 2^32), got {self.seed}")
        object.__setattr__(self, "delay", int(self.delay))
        object.__setattr__(self, "seed", int(self.seed))

    @property
    def sensing(self) -> bool:
        """A fault of what the controller is given (delay or noise)."""
        return self.delay > 0 or self.noise > 0

    def as_dict(self) -> dict:
        """The settings as metrics.json records them."""
        d = asdict(self)
        d["pushes"] = [{"force": list(p.force), "t": p.t, "duration": p.duration, "impulse": p.impulse,
                        "spec": str(p)} for p in self.pushes]
        d["velocity_rule"] = VELOCITY_RULE if self.noise > 0 else "exact joint rates (no --noise)"
        return d

    def lines(self) -> list[str]:
        """The settings in words (report.md); empty without faults."""
        out = [f"push {p} (force N, world axes; from t = {p.t:g} s for {p.duration:g} s on the base body: "
               f"impulse {p.impulse:.4g} N s)" for p in self.pushes]
        if self.mass_error:
            out.append(f"mass error {self.mass_error:+g}: link masses and inertias x {1 + self.mass_error:g} "
                       "(the controller's model unchanged)")
        if self.com_error:
            out.append(f"CoM error {self.com_error:+g} m: the base link's CoM moved along its x axis")
        if self.delay:
            out.append(f"delay {self.delay} control periods: the controller gets each measurement {self.delay} "
                       "ticks after it was taken")
        if self.noise:
            out.append(f"encoder noise sigma = {self.noise:g} rad (or m), seed {self.seed}; joint rates: "
                       f"{VELOCITY_RULE}")
        return out


# ----------------------------------------------------------------------------- the simulated robot


def perturb_model(model, data, base_body: int, *, mass_error: float = 0.0, com_error: float = 0.0) -> None:
    """Scale every body's mass and inertia by 1 + mass_error and move ``base_body``'s CoM by
    ``com_error`` along its x axis, in a compiled MjModel; recomputes the derived constants
    (subtree masses, ...)."""
    import mujoco

    s = 1.0 + mass_error
    model.body_mass[1:] *= s
    model.body_inertia[1:] *= s
    model.body_ipos[base_body, 0] += com_error
    mujoco.mj_setConst(model, data)


class PushSchedule:
    """The pushes of a run applied to one body, in scenario time ``t = data.time - t0``."""

    def __init__(self, pushes, body: int, t0: float, timestep: float):
        self.pushes, self.body, self.t0, self.h = tuple(pushes), int(body), float(t0), float(timestep)

    def force_at(self, t: float) -> np.ndarray:
        """Sum of the pushes active at scenario time t (``p.t <= t < p.t + p.duration``), N."""
        f = np.zeros(3)
        for p in self.pushes:
            if p.t <= t < p.t + p.duration:
                f += p.force
        return f

    def apply(self, data) -> None:
        """Set the base body's external force for the physics step starting now (its midpoint decides)."""
        data.xfrc_applied[self.body, :3] = self.force_at(data.time - self.t0 + 0.5 * self.h)
        data.xfrc_applied[self.body, 3:] = 0.0

    def last_step_force(self, t: float) -> np.ndarray:
        """The force of the physics step that ended at scenario time t (what a sample at t reflects)."""
        return self.force_at(t - 0.5 * self.h)


class Sensors:
    """What the controller is given of a measured :class:`ifpc.sim.measure.State`: encoder noise, joint
    rates from the noisy encoders and a delay of whole ticks (see the module docstring)."""

    def __init__(self, dt: float, *, noise: float = 0.0, delay: int = 0, seed: int = 0):
        self.dt, self.noise, self.delay = float(dt), float(noise), int(delay)
        self.rng = np.random.default_rng(seed)
        self.prev_reading = None
        self.queue: deque = deque()

    def __call__(self, st):
        if self.noise > 0:
            reading = st.theta + self.rng.normal(0.0, self.noise, st.theta.shape)
            rate = np.zeros_like(reading) if self.prev_reading is None else (reading - self.prev_reading) / self.dt
            self.prev_reading = reading
            st = replace(st, theta=reading, dtheta=rate)
        self.queue.append(st)
        if len(self.queue) > self.delay + 1:
            self.queue.popleft()
        return self.queue[0]
