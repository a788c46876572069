#!/usr/bin/env python3
"""Record a controller input trace from the MuJoCo harness, read it back, replay it through the
Python-driven runtime (ifpc.runtime.controller), and read what the C program wrote.

    python examples/firmware_loop/ifpc_trace.py record paper build/paper.trace     # hrp2_sagittal
    python examples/firmware_loop/ifpc_trace.py record talos-one-foot build/talos.trace --duration 6
    python examples/firmware_loop/ifpc_trace.py record talos-walk build/walk.trace --steps 2   # both feet
    python examples/firmware_loop/ifpc_trace.py replay build/paper.trace build/paper_py.csv --folder generated/hrp2_sagittal
    python examples/firmware_loop/ifpc_trace.py check     # every scenario: record, build, run, compare, time
    python examples/firmware_loop/ifpc_trace.py check talos-walk --steps 2

A trace holds what the controller was given at every 5 ms tick of a closed-loop run of an
`ifpc sim` scenario (sim/scenarios.py, sim/walk.py): the measured theta, dtheta and base pose, and
the references of that tick (motion generator output). Replaying it is open loop: the same inputs,
tick after tick, whatever the outputs - so the C program and the Python-driven runtime can be
compared number for number.

A walk (talos-walk) runs two controllers, one per support foot (sim/walk.py, _WalkPolicy): instance
0 on generated/talos_rf (right foot), instance 1 on generated/talos_rf_second (left foot), the same
joints in the same order. Each tick one of them ticks, on the base pose measured in its support
frame S_k and the references of the current segment; at a support exchange the new one restarts
from the last references of the old one, ctrl.reset(clip(theta_ref, theta_min, theta_max),
dtheta_ref), those of the last tick whose status was >= 0. The trace says per tick which instance
ticks, and lists the resets; the C program (built with both folders, CMakeLists.txt IFPC_FOLDER2)
and replay() do the same.

Binary format (native byte order, IEEE-754 doubles; main.c reads it; a float build rounds them):

    header, 64 bytes:  char magic[8] = "IFPCTRC3"
                       int32 nj, nt, ne, ticks, second_foot (of instance 0; -1: none), has_base_pose,
                             instances (1 or 2), resets (>= 1)
                       double dt
                       int32 second_foot of instance 1 (-1: none, or one instance), zero padding to 64 bytes
    models:            char name[instances][32]: each instance's generated prefix, NUL-padded (the C
                       program checks that it runs those models, in that order)
    gains:             per instance, every field of ifpc_gains_t in struct order (ints as doubles):
                       double kF_v[nt], kF_p[nt], kF_i[nt], kP_v[ne][nt], kP_p[ne][nt], kJ_v[nj],
                       kJ_p[nj], kC_p[nt], rcond_support, rcond_ext, limit_tol, integrate_measured,
                       kL_p[nj], limit_band[nj], limit_weight, armature[nj], inertia_weighted
    resets:            per reset, by tick (at most one per tick, the first at tick 0, mode 0):
                       double tick (it is reset before that tick), instance, mode, theta0[nj], dtheta0[nj]
                       mode 0 (RESET_STATE): ifpc_reset(theta0, dtheta0);
                       mode 1 (RESET_EXCHANGE): ifpc_reset(clip(theta_ref, THETA_MIN, THETA_MAX), dtheta_ref)
                       with the references of the last tick, of any instance, whose status was >= 0
                       and the limits of the instance reset (its generated header); theta0, dtheta0
                       are then what the recorded run passed (a double replay recomputes them exactly)
    each tick:         double t, phase (0 single, 1 double), instance (0 or 1: the one the last reset started),
                       theta[nj], dtheta[nj], base_pose[16] (B in S, row-major; zeros if none),
                       Q[nt], iQ[nt], iiQ[nt], ext_pose[ne][16], ext_vel[ne][nt], ext_acc[ne][nt],
                       posture[nj]

Older formats stay readable (here and, IFPCTRC2, by main.c): "IFPCTRC2" has one instance (header ints
6 and 7 zero, no models block), then double theta0[nj], dtheta0[nj] (its one reset), the gains, and
ticks without the instance column; "IFPCTRC1" is IFPCTRC2 with only the first 12 gains fields (the
others: the C defaults).

Recording wraps the controllers the scenario builds (ifpc.runtime.controller.Controller is replaced
by a recording factory for the run; whatever reset states and gains the scenario chooses are
recorded), so the replay starts from the same memory with the same gains.
"""

from __future__ import annotations

import argparse
import dataclasses
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

MAGIC = b"IFPCTRC3"
MAGIC_V2 = b"IFPCTRC2"  # one instance, one reset
MAGIC_V1 = b"IFPCTRC1"  # older traces: only the first 12 gains fields (the others: the C defaults)
INT_GAINS = ("integrate_measured", "inertia_weighted")
HEADER = struct.Struct("<8s8id")  # 8 + 32 + 8 = 48 bytes, then (v3) int32 second_foot of instance 1, padded to 64
HEADER_SIZE = 64
NAME_SIZE = 32
MAX_INSTANCES = 2
RESET_STATE, RESET_EXCHANGE = 0, 1
# scenario -> the generated folders of its instances (a walk: the right foot's, then the left foot's)
SCENARIO_FOLDERS = {"paper": ("hrp2_sagittal",), "talos-one-foot": ("talos_rf",),
                    "talos-walk": ("talos_rf", "talos_rf_second")}


@dataclass
class Reset:
    """Before tick `tick`, instance `instance` restarts: mode RESET_STATE to (theta0, dtheta0), mode
    RESET_EXCHANGE to the last references with status >= 0 (theta_ref clipped to its joint limits)."""

    tick: int
    instance: int
    mode: int
    theta0: np.ndarray
    dtheta0: np.ndarray


@dataclass
class Trace:
    nj: int
    nt: int
    ne: int
    dt: float
    second_foot: int           # extremity index, -1 for none (of instance 0)
    theta0: np.ndarray         # (nj,) the first reset's state
    dtheta0: np.ndarray        # (nj,)
    t: np.ndarray              # (ticks,)
    phase: np.ndarray          # (ticks,) 0 single, 1 double
    theta: np.ndarray          # (ticks, nj)
    dtheta: np.ndarray         # (ticks, nj)
    base_pose: np.ndarray      # (ticks, 4, 4)
    Q: np.ndarray              # (ticks, nt)
    iQ: np.ndarray
    iiQ: np.ndarray
    ext_pose: np.ndarray       # (ticks, ne, 4, 4)
    ext_vel: np.ndarray        # (ticks, ne, nt)
    ext_acc: np.ndarray
    posture: np.ndarray        # (ticks, nj)
    gains: dict | None = None  # GAINS names -> arrays / floats (ifpc.runtime.controller.Gains fields), of instance 0
    theta_ref: np.ndarray | None = None  # (ticks, nj) what the recorded run's controller answered (not stored)
    instance: np.ndarray | None = None   # (ticks,) the instance of each tick (None: 0)
    resets: list | None = None           # [Reset] (None: one, RESET_STATE to theta0, dtheta0 at tick 0)
    models: tuple = ()                   # each instance's generated prefix (() unknown: an IFPCTRC1/2 trace)
    second_foot1: int = -1               # instance 1's second foot
    gains1: dict | None = None           # instance 1's gains (None: one instance)

    @property
    def ticks(self) -> int:
        return len(self.t)

    @property
    def instances(self) -> int:
        return 1 if self.gains1 is None else 2

    def tick_instances(self) -> np.ndarray:
        """The instance of each tick, (ticks,) ints."""
        return np.zeros(self.ticks, dtype=int) if self.instance is None else np.asarray(self.instance, dtype=int)

    def reset_list(self) -> list[Reset]:
        if self.resets is not None:
            return list(self.resets)
        return [Reset(0, 0, RESET_STATE, np.asarray(self.theta0, float), np.asarray(self.dtheta0, float))]

    def instance_gains(self, i: int) -> dict:
        return self.gains if i == 0 else self.gains1

    def instance_second_foot(self, i: int) -> int:
        return self.second_foot if i == 0 else self.second_foot1

    def check(self) -> None:
        """ValueError unless the resets and the instances of the ticks agree (the format's rules)."""
        inst, resets = self.tick_instances(), self.reset_list()
        if not resets or resets[0].tick != 0 or resets[0].mode != RESET_STATE:
            raise ValueError("trace: the first reset must be at tick 0, mode RESET_STATE")
        ticks = [r.tick for r in resets]
        if any(b <= a for a, b in zip(ticks, ticks[1:])) or ticks[-1] >= self.ticks:
            raise ValueError(f"trace: reset ticks {ticks} not ascending in [0, {self.ticks})")
        if len(self.models) not in (0, self.instances) or self.instances > MAX_INSTANCES:
            raise ValueError(f"trace: {self.instances} instances, models {self.models}")
        want = np.zeros(self.ticks, dtype=int)
        for r in resets:
            if not 0 <= r.instance < self.instances or r.mode not in (RESET_STATE, RESET_EXCHANGE):
                raise ValueError(f"trace: reset at tick {r.tick}: instance {r.instance}, mode {r.mode}")
            want[r.tick:] = r.instance
        if not np.array_equal(inst, want):
            k = int(np.flatnonzero(inst != want)[0])
            raise ValueError(f"trace: tick {k} runs instance {inst[k]}, its last reset started {want[k]}")

    def _layout(self, version: int = 3):
        nj, nt, ne = self.nj, self.nt, self.ne
        return [("t", ()), ("phase", ())] + [("instance", ())] * (version >= 3) + [
                ("theta", (nj,)), ("dtheta", (nj,)), ("base_pose", (4, 4)),
                ("Q", (nt,)), ("iQ", (nt,)), ("iiQ", (nt,)), ("ext_pose", (ne, 4, 4)), ("ext_vel", (ne, nt)),
                ("ext_acc", (ne, nt)), ("posture", (nj,))]

    def _gains_layout(self):
        nj, nt, ne = self.nj, self.nt, self.ne
        return [("kF_v", (nt,)), ("kF_p", (nt,)), ("kF_i", (nt,)), ("kP_v", (ne, nt)), ("kP_p", (ne, nt)),
                ("kJ_v", (nj,)), ("kJ_p", (nj,)), ("kC_p", (nt,)), ("rcond_support", ()), ("rcond_ext", ()),
                ("limit_tol", ()), ("integrate_measured", ()), ("kL_p", (nj,)), ("limit_band", (nj,)),
                ("limit_weight", ()), ("armature", (nj,)), ("inertia_weighted", ())]

    def write(self, path) -> None:
        """Writes the trace as IFPCTRC3."""
        self.check()
        resets = self.reset_list()
        models = tuple(self.models) or ("",) * self.instances
        head = HEADER.pack(MAGIC, self.nj, self.nt, self.ne, self.ticks, self.second_foot, 1, self.instances,
                           len(resets), self.dt) + struct.pack("<i", self.second_foot1 if self.instances > 1 else -1)
        names = b"".join(m.encode().ljust(NAME_SIZE, b"\0") for m in models)
        if len(names) != NAME_SIZE * self.instances:
            raise ValueError(f"trace: model names {models} longer than {NAME_SIZE - 1} bytes")
        cols = [np.asarray(self.tick_instances() if n == "instance" else getattr(self, n), dtype="<f8").reshape(self.ticks, -1)
                for n, _ in self._layout()]
        body = np.concatenate(cols, axis=1)
        gains = [np.asarray(self.instance_gains(i)[n], dtype="<f8").reshape(-1)
                 for i in range(self.instances) for n, _ in self._gains_layout()]
        recs = [np.concatenate([[r.tick, r.instance, r.mode], np.asarray(r.theta0, float), np.asarray(r.dtheta0, float)])
                for r in resets]
        with open(path, "wb") as f:
            f.write(head.ljust(HEADER_SIZE, b"\0"))
            f.write(names)
            f.write(np.concatenate(gains + recs).astype("<f8").tobytes())
            f.write(np.ascontiguousarray(body).tobytes())

    @classmethod
    def read(cls, path) -> "Trace":
        data = Path(path).read_bytes()
        magic, nj, nt, ne, ticks, second_foot, _, n_inst, n_resets, dt = HEADER.unpack_from(data)
        if magic not in (MAGIC, MAGIC_V2, MAGIC_V1):
            raise ValueError(f"{path}: not an IFPC trace (magic {magic!r})")
        v3 = magic == MAGIC
        offset, models, second_foot1 = HEADER_SIZE, (), -1
        if v3:
            if not (1 <= n_inst <= MAX_INSTANCES and n_resets >= 1):
                raise ValueError(f"{path}: {n_inst} instances, {n_resets} resets")
            (second_foot1,) = struct.unpack_from("<i", data, HEADER.size)
            models = tuple(data[HEADER_SIZE + NAME_SIZE * i:HEADER_SIZE + NAME_SIZE * (i + 1)].rstrip(b"\0").decode()
                           for i in range(n_inst))
            offset += NAME_SIZE * n_inst
        else:
            n_inst, n_resets = 1, 1
        vals = np.frombuffer(data, dtype="<f8", offset=offset)
        proto = cls(nj, nt, ne, dt, second_foot, None, None, *([None] * 12))
        k = 0 if v3 else 2 * nj
        all_gains = []
        for _ in range(n_inst):
            g = {}
            for name, shape in proto._gains_layout()[: 12 if magic == MAGIC_V1 else None]:
                n = int(np.prod(shape))
                v = vals[k:k + n].reshape(shape).copy()
                g[name] = float(v) if shape == () else v
                k += n
            all_gains.append(g)
        if v3:
            rec = 3 + 2 * nj
            resets = []
            for r in range(n_resets):
                a = vals[k + r * rec:k + (r + 1) * rec]
                resets.append(Reset(int(a[0]), int(a[1]), int(a[2]), a[3:3 + nj].copy(), a[3 + nj:].copy()))
            k += n_resets * rec
        else:
            resets = [Reset(0, 0, RESET_STATE, vals[:nj].copy(), vals[nj:2 * nj].copy())]
        layout = proto._layout(3 if v3 else 2)
        width = sum(int(np.prod(s)) for _, s in layout)
        body = vals[k:].reshape(ticks, width)
        k = 0
        for name, shape in layout:
            n = int(np.prod(shape))
            setattr(proto, name, body[:, k:k + n].reshape((ticks, *shape)).copy())
            k += n
        proto.instance = proto.instance.astype(int) if v3 else np.zeros(ticks, dtype=int)
        proto.theta0, proto.dtheta0 = resets[0].theta0, resets[0].dtheta0
        proto.gains, proto.gains1 = all_gains[0], all_gains[1] if n_inst > 1 else None
        proto.resets, proto.models, proto.second_foot1 = resets, models, second_foot1 if n_inst > 1 else -1
        proto.check()
        return proto

    def gains_object(self, i: int = 0):
        """The recorded gains of instance i as an ifpc.runtime.controller.Gains."""
        from ifpc.runtime.controller import Gains

        g = dict(self.instance_gains(i))
        for name in INT_GAINS:
            if name in g:
                g[name] = bool(g[name])
        return Gains(**g)

    def reference(self, k: int):
        """The ifpc.runtime.controller.Reference of tick k."""
        from ifpc.runtime.controller import Phase, Reference

        return Reference(Q=self.Q[k], iQ=self.iQ[k], iiQ=self.iiQ[k], ext_pose=self.ext_pose[k], ext_vel=self.ext_vel[k],
                         ext_acc=self.ext_acc[k], posture=self.posture[k], phase=Phase(int(self.phase[k])))


def _phase(p) -> int:
    """0 single, 1 double support, from a Phase, an int or "single" / "double"."""
    from ifpc.runtime.controller import Phase

    return int(Phase[p.upper()]) if isinstance(p, str) else int(Phase(int(p)))


@dataclass
class _Run:
    """What a recorded run gave its controllers: every tick (with its instance) and every reset."""

    ctrls: list = field(default_factory=list)     # the real controllers, by instance (construction order)
    ticks: list = field(default_factory=list)     # (instance, theta, dtheta, base_pose, ref, phase, theta_ref)
    resets: list = field(default_factory=list)    # Reset
    last: object = None                           # the last TickResult with status >= 0, of any instance


class _Recording:
    """A controller that records every reset and tick (inputs, instance and theta_ref) and otherwise is the one
    it wraps."""

    def __init__(self, ctrl, run: _Run, index: int):
        self._ctrl, self._run, self._index = ctrl, run, index

    # Controller.tick_packed takes a packed reference row, not the Reference the trace records: hidden, so that
    # the scenario's policy ticks through tick() (the same C inputs, tested in tests/sim/test_sample_exact.py)
    _HIDDEN = frozenset({"tick_packed", "reference_table"})

    def __getattr__(self, name):
        if name in self._HIDDEN:
            raise AttributeError(name)
        return getattr(self._ctrl, name)

    def reset(self, theta0, dtheta0=None):
        c, run = self._ctrl, self._run
        t0 = np.array(theta0, float)
        d0 = np.zeros_like(t0) if dtheta0 is None else np.array(dtheta0, float)
        mode = RESET_STATE
        last = run.last
        if run.resets and last is not None and np.array_equal(t0, np.clip(last.theta_ref, c.theta_min, c.theta_max)) \
                and np.array_equal(d0, last.dtheta_ref):
            mode = RESET_EXCHANGE  # what sim/walk.py does at a support exchange: the C program redoes it
        run.resets.append(Reset(len(run.ticks), self._index, mode, t0, d0))
        return c.reset(theta0, dtheta0)

    def tick(self, theta, dtheta, ref, base_pose=None, phase=None):
        res = self._ctrl.tick(theta, dtheta, ref, base_pose=base_pose, phase=phase)
        self._run.ticks.append((self._index, np.array(theta, float), np.array(dtheta, float),
                                np.eye(4) if base_pose is None else np.array(base_pose, float).reshape(4, 4),
                                ref.copy(), ref.phase if phase is None else phase, res.theta_ref.copy()))
        if res.ok:
            self._run.last = res
        return res


def _is_walk(scenario: str) -> bool:
    from ifpc import registry

    return registry.get(scenario).kind == "walk"


def record(scenario: str, path=None, *, duration: float | None = None, folder=None, steps: int | None = None) -> Trace:
    """Run `scenario` closed loop in the MuJoCo harness (ifpc.sim.scenarios.run_scenario, or for a walk
    ifpc.sim.walk.run_walk, `steps` steps) and record every controller input, the instance of every tick, the
    resets, the gains and the controllers' theta_ref."""
    from ifpc.runtime import controller as controller_mod

    run = _Run()
    real = controller_mod.Controller

    def recording_controller(*args, **kwargs):
        ctrl = real(*args, **kwargs)
        run.ctrls.append(ctrl)
        return _Recording(ctrl, run, len(run.ctrls) - 1)

    walk = _is_walk(scenario)
    if steps is not None and not walk:
        raise ValueError(f"--steps is for a walk; scenario '{scenario}' is not one")
    # the scenario builds its controllers with `from ifpc.runtime.controller import Controller` at run time
    controller_mod.Controller = recording_controller
    try:
        if walk:
            from ifpc.sim.walk import run_walk

            run_walk(scenario, None, folder=folder, steps=steps, duration=duration, progress=False, write=False)
        else:
            from ifpc.sim import scenarios

            scenarios.run_scenario(scenario, None, duration=duration, folder=folder, progress=False, write=False)
    finally:
        controller_mod.Controller = real
    ctrls, ticks = run.ctrls, run.ticks
    if not 1 <= len(ctrls) <= MAX_INSTANCES:
        raise RuntimeError(f"scenario {scenario}: {len(ctrls)} controllers (the trace holds 1 or {MAX_INSTANCES})")
    if not run.resets or run.resets[0].tick != 0:
        raise RuntimeError(f"scenario {scenario}: no controller reset before the first tick")
    c0 = ctrls[0]
    for c in ctrls[1:]:
        if (c.nj, c.nt, c.ne, c.dt, c.real, c.joint_names) != (c0.nj, c0.nt, c0.ne, c0.dt, c0.real, c0.joint_names):
            raise RuntimeError(f"scenario {scenario}: {c.name} and {c0.name} differ in joints, dimensions, dt or real type")
    n = len(ticks)
    nj, ne, nt = c0.nj, c0.ne, c0.nt

    def gains_of(c):
        # every Gains field (the whole ifpc_gains_t), so that a trace reproduces any gains
        g = c.gains
        return {f.name: (np.asarray(getattr(g, f.name), float) if isinstance(getattr(g, f.name), np.ndarray)
                         else float(getattr(g, f.name))) for f in dataclasses.fields(g)}

    def stack(i, shape):
        return np.array([tk[i] for tk in ticks], dtype=float).reshape((n, *shape))

    refs = [tk[4] for tk in ticks]

    def per_ext(name, shape):
        return np.array([np.asarray(getattr(r, name), float).reshape(shape) for r in refs]).reshape((n, *shape))

    def second_foot(c):
        return -1 if c.second_foot is None else int(c.second_foot)

    r0 = run.resets[0]
    tr = Trace(nj, nt, ne, c0.dt, second_foot(c0), r0.theta0, r0.dtheta0,
               np.arange(n) * c0.dt, np.array([_phase(tk[5]) for tk in ticks], dtype=float),
               stack(1, (nj,)), stack(2, (nj,)), stack(3, (4, 4)),
               np.array([r.Q for r in refs], float).reshape(n, nt), np.array([r.iQ for r in refs], float).reshape(n, nt),
               np.array([r.iiQ for r in refs], float).reshape(n, nt),
               per_ext("ext_pose", (ne, 4, 4)), per_ext("ext_vel", (ne, nt)), per_ext("ext_acc", (ne, nt)),
               np.array([r.posture for r in refs], float).reshape(n, nj), gains_of(c0), stack(6, (nj,)),
               instance=np.array([tk[0] for tk in ticks], dtype=int), resets=list(run.resets),
               models=tuple(c.name for c in ctrls),
               second_foot1=second_foot(ctrls[1]) if len(ctrls) > 1 else -1,
               gains1=gains_of(ctrls[1]) if len(ctrls) > 1 else None)
    tr.check()
    if path is not None:
        tr.write(path)
    return tr


def instance_folders(folder, trace: Trace) -> list[Path]:
    """The generated folder of each instance of the trace: `folder` a sequence of them, or the folder of instance 0
    (instance 1 then the folder rooted at the other foot beside it, <folder>_second)."""
    from ifpc.manifest import Manifest

    if isinstance(folder, (str, Path)):
        folders = [Path(folder)]
        if trace.instances > 1:
            other = Manifest.load(Path(folder).resolve()).other_folder
            if other is None:
                raise ValueError(f"{folder}: the trace runs two instances and the folder has none beside it")
            folders.append(other)
    else:
        folders = [Path(f) for f in folder]
    if len(folders) < trace.instances:
        raise ValueError(f"the trace runs {trace.instances} instances, {len(folders)} folders given")
    return folders[:trace.instances]


def replay(folder, trace: Trace, *, gains=None) -> tuple[np.ndarray, np.ndarray]:
    """theta_ref (ticks, nj) and status (ticks,) of the Python-driven runtime ticked over the trace, open loop:
    each tick on its instance, each instance reset as the trace says (RESET_EXCHANGE: from the replay's own last
    references with status >= 0, theta_ref clipped to the joint limits, as sim/walk.py does and main.c redoes).
    folder: see instance_folders. gains: one Gains per instance (default: the recorded ones)."""
    from ifpc.runtime.controller import Controller

    ctrls = []
    for i, f in enumerate(instance_folders(folder, trace)):
        sf = trace.instance_second_foot(i)
        c = Controller(f, trace.dt, gains=trace.gains_object(i) if gains is None else gains[i],
                       second_foot=None if sf < 0 else sf)
        if trace.models and c.name != trace.models[i]:
            raise ValueError(f"instance {i} of the trace is {trace.models[i]}, {f} is {c.name}")
        ctrls.append(c)
    resets = {r.tick: r for r in trace.reset_list()}
    inst = trace.tick_instances()
    out = np.zeros((trace.ticks, trace.nj))
    status = np.zeros(trace.ticks, dtype=int)
    last = None
    for k in range(trace.ticks):
        r = resets.get(k)
        if r is not None:
            c = ctrls[r.instance]
            if r.mode == RESET_EXCHANGE:
                if last is None:
                    raise ValueError(f"tick {k}: a support exchange before any tick with status >= 0")
                c.reset(np.clip(last.theta_ref, c.theta_min, c.theta_max), last.dtheta_ref)
            else:
                c.reset(r.theta0, r.dtheta0)
        res = ctrls[inst[k]].tick(trace.theta[k], trace.dtheta[k], trace.reference(k), base_pose=trace.base_pose[k])
        out[k] = res.theta_ref
        status[k] = int(res.status)
        if res.ok:
            last = res
    return out, status


def read_output(path) -> dict:
    """What main.c wrote: {'tick', 't', 'status', 'instance', 'tick_ns', 'theta_ref' (ticks, nj)} and the summary
    comments."""
    lines = Path(path).read_text().splitlines()
    summary = {}
    rows = []
    header = None
    for line in lines:
        if line.startswith("#"):
            for part in line[1:].split():
                if "=" in part:
                    k, v = part.split("=", 1)
                    try:
                        summary[k] = float(v)
                    except ValueError:
                        summary[k] = v
        elif header is None:
            header = line.split(",")
        else:
            rows.append([float(x) for x in line.split(",")])
    a = np.array(rows, dtype=float).reshape(len(rows), len(header))
    cols = {h: i for i, h in enumerate(header)}
    th = [i for h, i in cols.items() if h.startswith("theta_ref")]
    inst = a[:, cols["instance"]].astype(int) if "instance" in cols else np.zeros(len(rows), dtype=int)
    return {"tick": a[:, cols["tick"]].astype(int), "t": a[:, cols["t"]], "status": a[:, cols["status"]].astype(int),
            "instance": inst, "tick_ns": a[:, cols["tick_ns"]], "theta_ref": a[:, th], "summary": summary}


EXAMPLE = Path(__file__).resolve().parent
REPO = EXAMPLE.parents[1]


def build_example(folder, build_dir, *, cmake_args=()) -> Path:
    """Configure and build this example (CMakeLists.txt) for a generated folder, or two (a sequence: both
    instances in one program, IFPC_FOLDER and IFPC_FOLDER2); returns the executable."""
    import os
    import subprocess

    folders = [Path(folder)] if isinstance(folder, (str, Path)) else [Path(f) for f in folder]
    if not 1 <= len(folders) <= MAX_INSTANCES:
        raise ValueError(f"build_example: 1 or {MAX_INSTANCES} folders, got {len(folders)}")
    second = str(folders[1].resolve()) if len(folders) > 1 else ""  # explicit: the cache keeps an earlier value
    build_dir = Path(build_dir)
    for cmd in (["cmake", "-S", str(EXAMPLE), "-B", str(build_dir), f"-DIFPC_FOLDER={folders[0].resolve()}",
                 f"-DIFPC_FOLDER2={second}", *cmake_args],
                ["cmake", "--build", str(build_dir), "-j", str(os.cpu_count() or 1)]):
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}")
    return build_dir / "firmware_loop"


def run_example(exe, trace_path, out_csv, *, period_ms: float = 0.0, repeat: int = 1, ticks: int | None = None) -> dict:
    """Run the C program over a trace file; returns read_output of what it wrote."""
    import subprocess

    cmd = [str(exe), str(trace_path), str(out_csv), "--period-ms", repr(float(period_ms)), "--repeat", str(repeat)]
    if ticks is not None:
        cmd += ["--ticks", str(ticks)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({res.returncode}): {res.stderr.strip()}")
    return read_output(out_csv)


def tick_stats(out: dict) -> dict:
    """Tick times of a run (us): worst and percentiles over every tick and over the ticks that updated the references."""
    us = out["tick_ns"] * 1e-3
    ok = out["status"] >= 0
    stats = {"ticks": int(len(us)), "ok_ticks": int(ok.sum()),
             "worst_us": float(us.max()), "mean_us": float(us.mean()), "p99_us": float(np.percentile(us, 99))}
    if ok.any():
        stats.update(worst_ok_us=float(us[ok].max()), mean_ok_us=float(us[ok].mean()),
                     p99_ok_us=float(np.percentile(us[ok], 99)))
    return stats


def check(scenarios, build_root, *, duration=None, steps=None, repeat: int = 5, paced_ticks: int = 400) -> list[dict]:
    """Record, build, run and compare, per scenario: the C program against the Python-driven runtime (`steps`: of
    a walk)."""
    rows = []
    build_root = Path(build_root)
    build_root.mkdir(parents=True, exist_ok=True)
    for sc in scenarios:
        robots = SCENARIO_FOLDERS[sc]
        name = "+".join(robots)
        folders = [REPO / "generated" / r for r in robots]
        tpath = build_root / f"{sc}.trace"
        tr = record(sc, tpath, duration=duration, steps=steps if _is_walk(sc) else None)
        exe = build_example(folders, build_root / f"build-{name}")
        py, py_status = replay(folders, tr)
        raw = run_example(exe, tpath, build_root / f"{sc}_raw.csv", period_ms=0.0, repeat=1)
        best = run_example(exe, tpath, build_root / f"{sc}_best.csv", period_ms=0.0, repeat=repeat)
        paced = run_example(exe, tpath, build_root / f"{sc}_paced.csv", period_ms=tr.dt * 1e3, repeat=1,
                            ticks=min(tr.ticks, paced_ticks))
        resets = tr.reset_list()
        rows.append({
            "scenario": sc, "robot": name, "ticks": tr.ticks, "instances": tr.instances,
            "resets": [{"tick": r.tick, "instance": r.instance,
                        "mode": "exchange" if r.mode == RESET_EXCHANGE else "state"} for r in resets],
            "max_abs_diff_vs_python": float(np.abs(raw["theta_ref"] - py).max()),
            "max_abs_diff_vs_recorded": float(np.abs(raw["theta_ref"] - tr.theta_ref).max()),
            "status_equal": bool(np.array_equal(raw["status"], py_status)),
            "instance_equal": bool(np.array_equal(raw["instance"], tr.tick_instances())),
            "exchanges": int(raw["summary"].get("exchanges", 0)),
            "raw": tick_stats(raw), "best_of_repeat": tick_stats(best) | {"repeat": repeat},
            "paced": {"ticks": int(paced["summary"]["ticks"]), "wall_s": paced["summary"]["wall_s"],
                      "overruns": int(paced["summary"]["overruns"]), **tick_stats(paced)},
        })
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="Record, replay and inspect IFPC controller traces.")
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record", help="run an `ifpc sim` scenario in MuJoCo and record the controller inputs")
    r.add_argument("scenario", choices=sorted(SCENARIO_FOLDERS))
    r.add_argument("out", type=Path)
    r.add_argument("--duration", type=float, default=None, help="seconds (default: the whole scenario)")
    r.add_argument("--steps", type=int, default=None, help="steps of a walk (default: the scenario's)")
    r.add_argument("--folder", type=Path, default=None, help="generated folder (default: the scenario's robot)")
    q = sub.add_parser("replay", help="tick the Python-driven runtime over a trace; write theta_ref as CSV")
    q.add_argument("trace", type=Path)
    q.add_argument("out", type=Path)
    q.add_argument("--folder", type=Path, nargs="+", required=True,
                   help="generated folder(s) the trace was recorded with, one per instance (default for the second: "
                        "the first's <folder>_second)")
    c = sub.add_parser("check", help="record, build, run the C program and compare with the Python-driven runtime")
    c.add_argument("scenario", nargs="*", help=f"scenarios (default: {', '.join(sorted(SCENARIO_FOLDERS))})")
    c.add_argument("--build", type=Path, default=REPO / "build" / "firmware_loop")
    c.add_argument("--duration", type=float, default=None)
    c.add_argument("--steps", type=int, default=None, help="steps of the walks (default: the scenario's; e.g. 2)")
    c.add_argument("--repeat", type=int, default=5, help="runs of each tick for the best-of timing (default 5)")
    c.add_argument("--paced-ticks", type=int, default=400, help="ticks of the run paced at the trace's period (default 400)")
    args = p.parse_args(argv)
    if args.cmd == "check":
        import json

        bad = [x for x in args.scenario if x not in SCENARIO_FOLDERS]
        if bad:
            p.error(f"unknown scenario '{bad[0]}' (valid: {', '.join(sorted(SCENARIO_FOLDERS))})")

        rows = check(args.scenario or sorted(SCENARIO_FOLDERS), args.build, duration=args.duration, steps=args.steps,
                     repeat=args.repeat, paced_ticks=args.paced_ticks)
        print(json.dumps(rows, indent=2))
        ok = all(r["max_abs_diff_vs_python"] <= 1e-12 and r["status_equal"] and r["instance_equal"] for r in rows)
        return 0 if ok else 1
    if args.cmd == "record":
        if args.steps is not None and not _is_walk(args.scenario):
            p.error(f"--steps is for a walk; scenario '{args.scenario}' is not one")
        tr = record(args.scenario, args.out, duration=args.duration, folder=args.folder, steps=args.steps)
        print(f"{args.out}: {tr.ticks} ticks of {tr.dt * 1e3:g} ms, nj {tr.nj}, nt {tr.nt}, ne {tr.ne}, "
              f"{tr.instances} instance(s) {', '.join(tr.models)}, {len(tr.reset_list())} reset(s)")
    else:
        tr = Trace.read(args.trace)
        th, st = replay(args.folder if len(args.folder) > 1 else args.folder[0], tr)
        inst = tr.tick_instances()
        with open(args.out, "w") as f:
            f.write("tick,t,status,instance," + ",".join(f"theta_ref{j}" for j in range(tr.nj)) + "\n")
            for k in range(tr.ticks):
                f.write(f"{k},{tr.t[k]!r},{st[k]},{inst[k]}," + ",".join(repr(float(x)) for x in th[k]) + "\n")
        print(f"{args.out}: {tr.ticks} ticks")
    return 0


if __name__ == "__main__":
    sys.exit(main())
