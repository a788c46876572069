"""A robustness campaign (``ifpc robustness``): the largest fault each controller survives, by bisection.

For one scenario, each *axis* is a family of faults ``faults(x)`` of magnitude ``x >= 0``
(:mod:`ifpc.sim.faults`):

* ``push <dir> @ t``: an impulse ``x`` (N s) along ``dir`` (+x, -x, +y, -y; the planar ``paper``
  only has +-x) on the base body, a constant force ``x / D`` over ``D = 0.1`` s from ``t``, at
  three moments of the motion; the run goes on for ``recovery`` s after the push;
* ``mass +`` / ``mass -``: mass error ``+x`` / ``-x`` (link masses and inertias x (1 +- x));
* ``CoM +x`` / ``CoM -x``: the base link's CoM moved by ``+-x`` m;
* ``delay``: ``x`` whole control periods (integer);
* ``noise``: encoder noise ``x`` rad (seed 0; rates from the noisy encoders).

A probe is one run (:func:`ifpc.sim.scenarios.simulate`); it *survives* when the harness's fall
detection (CoM below 60 % of its initial height, or base tilt over 45 deg, or a diverged state)
never fires. Assuming survival is monotone in ``x``, :class:`Bisection` brackets the threshold:
it probes the bound ``hi`` first (surviving it ends the search: "survives the whole range"),
then halves ``[lo, hi]`` (linear and integer axes: ``lo = 0`` is the fault-free run; the
noise axis bisects geometrically from a floor, which it probes) until ``hi - lo <= tol``
(noise: ``hi / lo <= tol``). The result is ``lo``, the largest magnitude that survived, with
``hi``, the smallest that fell.

Every axis is searched twice: with the IFPC controller (``"ifpc"``) and with the *baseline*,
the servos alone holding the initial posture (``"hold"``: no motion, no measurement read, so
delay and noise cannot reach it; on ``talos-one-foot`` it stands on both feet throughout).

The searches run concurrently: every pending probe of every search is a task of a
``concurrent.futures`` executor, local processes (:func:`local_executor`) or a Dask
distributed cluster (:func:`dask_executor`, ``dask.distributed`` imported only then); a search
submits its next probe when its last one returns. :func:`plan` gives the full and the quick
(one moment, shorter runs, coarser tolerances) campaigns.
"""

from __future__ import annotations

import math
import os
import time
from concurrent.futures import FIRST_COMPLETED, wait
from contextlib import contextmanager
from dataclasses import asdict, dataclass

from ifpc.sim.faults import Faults, Push

__all__ = ["Axis", "Plan", "Bisection", "plan", "axes", "probe", "run_campaign", "local_executor", "dask_executor",
           "CampaignError", "MOMENTS", "CONTROLLER_LABELS"]

CONTROLLER_LABELS = {"ifpc": "IFPC", "hold": "baseline (posture hold)"}

#: the three moments of each scenario's motion the pushes hit (scenario time, s) and what happens then
MOMENTS = {
    "paper": ((3.0, "CoM ellipse"), (7.0, "CoM ellipse + hand circles"), (14.0, "CoM at rest, hand circles")),
    "talos-one-foot": ((1.0, "double support, CoM moving over the right foot"),
                       (7.0, "one foot, CoM ellipse + hand circles"), (14.0, "one foot, CoM at rest, hand circles")),
}

_DIRECTIONS = {"+x": (1.0, 0.0), "-x": (-1.0, 0.0), "+y": (0.0, 1.0), "-y": (0.0, -1.0)}


class CampaignError(ValueError):
    """The campaign cannot start (unknown scenario, the controller does not build, the scheduler does not
    answer or dask is missing): one line."""


@dataclass(frozen=True)
class Plan:
    """The settings of a campaign."""

    moments: tuple[float, ...]
    push_duration: float = 0.1        # s, D of every push
    recovery: float = 4.0             # s simulated after a push ends (a marginal push tips the robot over in ~3 s)
    static_duration: float | None = None  # s of the mass, CoM, delay and noise probes (None: the whole scenario)
    push_max_dv: float = 1.0          # impulse bound / robot mass, m/s
    push_tol_dv: float = 0.01         # impulse tolerance / robot mass, m/s
    mass_max: tuple[float, float] = (2.0, 0.9)  # bounds of mass +, mass -
    mass_tol: float = 0.02
    com_max: float = 1.0              # m
    com_tol: float = 0.002            # m
    delay_max: int = 40               # control periods
    noise_range: tuple[float, float] = (1e-5, 0.1)  # rad: floor, bound
    noise_ratio: float = 1.1          # geometric tolerance hi / lo
    only: tuple[str, ...] | None = None  # axis kinds to search (None: all)

    def static(self, duration: float) -> float:
        """Seconds of a mass, CoM, delay or noise probe in a scenario of ``duration`` s."""
        return duration if self.static_duration is None else min(self.static_duration, duration)


def plan(scenario: str, quick: bool = False) -> Plan:
    """The full campaign (three moments, the whole scenario for the static faults, fine tolerances) or the quick
    one (the first moment only, 4 s static runs, coarse tolerances)."""
    moments = tuple(t for t, _ in MOMENTS[scenario])
    if not quick:
        return Plan(moments=moments)
    return Plan(moments=moments[:1], static_duration=4.0, push_tol_dv=0.08, mass_tol=0.2,
                com_tol=0.02, delay_max=32, noise_ratio=2.0)


@dataclass(frozen=True)
class Axis:
    """One searched fault family: ``faults(x)`` for a magnitude x >= 0, probed over ``duration`` s."""

    key: str
    label: str
    kind: str              # push, mass, com, delay, noise
    unit: str
    hi: float
    tol: float
    scale: str             # linear, int, log
    duration: float
    lo: float = 0.0        # linear / int: the fault-free run; log: the floor (probed)
    sign: float = 1.0
    direction: tuple[float, float] = (0.0, 0.0)
    moment: float | None = None
    push_duration: float = 0.1

    def faults(self, x: float) -> Faults:
        if self.kind == "push":
            f = x / self.push_duration
            return Faults(pushes=(Push((f * self.direction[0], f * self.direction[1], 0.0), self.moment,
                                       self.push_duration),))
        if self.kind == "mass":
            return Faults(mass_error=self.sign * x)
        if self.kind == "com":
            return Faults(com_error=self.sign * x)
        if self.kind == "delay":
            return Faults(delay=int(x))
        return Faults(noise=x, seed=0)


def axes(p: Plan, *, mass: float, planar: bool, duration: float) -> list[Axis]:
    """The axes of a campaign on a robot of ``mass`` kg (pushes along y only when not ``planar``) in a
    scenario of ``duration`` s."""
    out = []
    dirs = ("+x", "-x") if planar else ("+x", "-x", "+y", "-y")
    static = p.static(duration)
    for t in p.moments:
        for d in dirs:
            out.append(Axis(f"push{d}@{t:g}", f"push {d} at t = {t:g} s", "push", "N s", hi=p.push_max_dv * mass,
                            tol=p.push_tol_dv * mass, scale="linear",
                            duration=min(duration, t + p.push_duration + p.recovery),
                            direction=_DIRECTIONS[d], moment=t, push_duration=p.push_duration))
    for sign, s in ((1.0, "+"), (-1.0, "-")):
        out.append(Axis(f"mass{s}", f"mass error {s}", "mass", "", hi=p.mass_max[sign < 0], tol=p.mass_tol,
                        scale="linear", duration=static, sign=sign))
    for sign, s in ((1.0, "+"), (-1.0, "-")):
        out.append(Axis(f"com{s}x", f"base CoM error {s}x", "com", "m", hi=p.com_max, tol=p.com_tol, scale="linear",
                        duration=static, sign=sign))
    out.append(Axis("delay", "measurement delay", "delay", "periods", hi=p.delay_max, tol=1, scale="int",
                    duration=static))
    out.append(Axis("noise", "encoder noise", "noise", "rad", hi=p.noise_range[1], tol=p.noise_ratio, scale="log",
                    duration=static, lo=p.noise_range[0]))
    return [a for a in out if p.only is None or a.kind in p.only]


class Bisection:
    """The bracket [lo survived, hi fell] of one axis and controller; :meth:`next` is the magnitude to probe
    (None: done)."""

    def __init__(self, axis: Axis):
        self.axis = axis
        self.lo = axis.lo if axis.scale != "log" else None   # largest survived (log: the floor until probed)
        self.hi = None                                       # smallest fell
        self.probes: list[dict] = []

    def next(self) -> float | None:
        a = self.axis
        if not self.probes:
            return a.hi
        if self.hi is None:                     # the bound survived
            return None
        if a.scale == "log":
            if self.lo is None:
                return None if any(p["x"] == a.lo for p in self.probes) else a.lo
            return None if self.hi / self.lo <= a.tol else math.sqrt(self.lo * self.hi)
        if self.hi - self.lo <= a.tol:
            return None
        return float((self.lo + self.hi) // 2) if a.scale == "int" else 0.5 * (self.lo + self.hi)

    def record(self, x: float, result: dict) -> None:
        self.probes.append({"x": x, **result})
        if result["fell"]:
            self.hi = x if self.hi is None else min(self.hi, x)
        else:
            self.lo = x if self.lo is None else max(self.lo, x)

    def result(self) -> dict:
        a = self.axis
        return {"survived": self.lo, "fell": self.hi, "bound": a.hi, "whole_range": self.hi is None,
                "probes": sorted(self.probes, key=lambda p: p["x"])}


def probe(scenario: str, controller: str, faults: Faults, duration: float) -> dict:
    """One run: {"fell", "t_fall", "wall"} (a run whose state diverged counts as a fall)."""
    from ifpc.sim.scenarios import simulate

    t0 = time.perf_counter()
    try:
        meta = simulate(scenario, duration=duration, controller=controller, faults=faults).log.meta
        fell, t_fall = bool(meta["fell"]), meta["t_fall"]
    except FloatingPointError:
        fell, t_fall = True, None
    return {"fell": fell, "t_fall": t_fall, "wall": time.perf_counter() - t0}


# ----------------------------------------------------------------------------- executors


@contextmanager
def local_executor(workers: int | None = None):
    """A ProcessPoolExecutor of ``workers`` processes (default ``os.cpu_count()``), spawned (no fork of a
    process holding MuJoCo and the controller's library)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=workers or os.cpu_count(),
                             mp_context=multiprocessing.get_context("spawn")) as ex:
        yield ex


@contextmanager
def dask_executor(address: str, timeout: float = 10.0):
    """A concurrent.futures executor on the Dask distributed scheduler at ``address`` (``tcp://host:port``);
    its workers need this package installed. CampaignError when dask.distributed is missing or the
    scheduler does not answer."""
    try:
        from distributed import Client
    except ImportError:
        raise CampaignError("--scheduler needs dask.distributed, which is not installed "
                            "(pip install 'ifpc[dask]')") from None
    try:
        client = Client(address, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise CampaignError(f"--scheduler {address}: cannot connect ({str(exc).splitlines()[0] or type(exc).__name__})") from None
    try:
        yield client.get_executor(pure=False)
    finally:
        client.close()


# ----------------------------------------------------------------------------- the campaign


def run_campaign(scenario: str, *, quick: bool = False, executor, where: str = "", the_plan: Plan | None = None,
                 progress: bool = False) -> dict:
    """Run every search of ``scenario``'s campaign (``the_plan``, default :func:`plan`) on ``executor``
    (``where`` says what it is, for the report); the robustness.json content."""
    from ifpc.sim.scenarios import CONTROLLERS, ScenarioError, prepare

    from ifpc.runtime.build import BuildError
    from ifpc.runtime.controller import Controller

    try:
        spec, model, config, sc, world, feas = prepare(scenario)
        Controller(model.folder, sc.dt)  # build (or find) the controller's library once, before any worker needs it
    except (ScenarioError, BuildError) as exc:
        raise CampaignError(str(exc).splitlines()[0]) from None
    p = the_plan or plan(scenario, quick)
    wall0 = time.perf_counter()
    todo = axes(p, mass=world.mass, planar=world.planar, duration=sc.duration)
    static = p.static(sc.duration)
    searches = {(a.key, c): Bisection(a) for a in todo for c in CONTROLLERS}
    nominal = {c: None for c in CONTROLLERS}
    pending = {}

    def submit(key, x):
        a = searches[key].axis
        pending[executor.submit(probe, scenario, key[1], a.faults(x), a.duration)] = (key, x)

    for c in CONTROLLERS:
        pending[executor.submit(probe, scenario, c, Faults(), static)] = (("nominal", c), None)
    for key, s in searches.items():
        submit(key, s.next())
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(desc=f"ifpc robustness {scenario}", unit="run", leave=False, dynamic_ncols=True, disable=None)
    try:
        while pending:
            done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            for fut in done:
                key, x = pending.pop(fut)
                res = fut.result()
                if bar is not None:
                    bar.update(1)
                if key[0] == "nominal":
                    nominal[key[1]] = res
                    continue
                s = searches[key]
                s.record(x, res)
                nxt = s.next()
                if nxt is not None:
                    submit(key, nxt)
    finally:
        if bar is not None:
            bar.close()
    n_runs = sum(len(s.probes) for s in searches.values()) + len(nominal)
    return {
        "scenario": scenario, "robot": model.name, "mass": world.mass, "planar": world.planar, "quick": quick,
        "plan": asdict(p), "moments": [{"t": t, "what": w} for t, w in MOMENTS[scenario] if t in p.moments],
        "controllers": {c: CONTROLLER_LABELS[c] for c in CONTROLLERS},
        "control_dt": sc.dt, "static_duration": static, "nominal": nominal,
        "axes": [{**asdict(a), "results": {c: searches[(a.key, c)].result() for c in CONTROLLERS}} for a in todo],
        "executor": where, "runs": n_runs, "wall_time": time.perf_counter() - wall0,
        "probe_wall_time": sum(pr["wall"] for s in searches.values() for pr in s.probes)
                           + sum(r["wall"] for r in nominal.values()),
    }

