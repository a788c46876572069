"""The scenario registry: one TOML file per scenario under scenarios/ (ifpc/scenarios/ when installed).

A scenario file holds everything a scenario is, as data:

* top level: ``name``, ``kind`` (``"motion"``, the default, or ``"walk"``), ``robot`` (the bundled robot it runs on, ``""`` for one that needs
  ``--robot``), ``planar``, ``duration`` and ``dt`` (s), ``summary`` (a few words for the
  description; empty: the robot's name), and optionally ``extends`` (the name of a scenario whose tables this one
  overrides: tables merge key by key, arrays and values replace);
* ``[motion]`` (built by :func:`ifpc.runtime.planning.build`): ``phases`` ([[t, "single" |
  "double"], ...]), ``steady`` ([t0, t1]: full amplitude), ``scale`` (``"fixed"``: lengths as
  written; ``"leg_length"``: times :func:`leg_length` / ``reference_leg_length``), ``zmp_margin``
  and ``halvings`` (the automatic reduction of a scaled motion), ``angular_momentum`` (``"zero"``, the
  default, or ``"planned"``: L_G(t) of a kinematic plan, ifpc.runtime.planning.planned_angular_momentum), ``com_to_support`` ([t0, t1]: the
  CoM blends over the support sole centre), ``[motion.com_ellipse]`` (x, z, period, t0, ramp_in,
  t_stop, ramp_out), ``[motion.hands]`` (radius, period, t0, lowest_at_start, optional
  plan_posture = [t0, t1]) and ``[motion.swing]`` (lift, t0, t1: the second foot rises in S);
* ``[motion]`` of a walk (built by :func:`ifpc.runtime.walking.walk`, run by :mod:`ifpc.sim.walk`):
  ``steps``, ``step_length`` (m), ``step_time`` (single support, s), ``double_time`` (s), ``lift`` (m)
  and ``rest`` (the initial and final double support, s);
* ``[sim]`` (read by :mod:`ifpc.sim.scenarios`): ``settle`` (s), ``marks`` ([[t, label]]),
  ``windows`` ([[label, t0, t1]]) and ``[sim.servo]`` (bandwidth_hz, damping_ratio, and either
  ``armature`` ([[joint glob, kg m^2]]) or ``armature_rule`` (the coefficient of the rule in
  :class:`ifpc.sim.world.ServoParams`; ``armature`` wins when a file and the one it extends give one each));
* ``notes``: report paragraphs, each a text whose ``{metric.path*factor:format}`` fields are filled
  from the run's metrics (:func:`fill`; a note whose figures the run lacks is left out);
* ``[[checks]]``: ``name``, ``metric`` (a dotted path into metrics.json), ``op`` (<, <=, >=, >),
  ``value``, optional ``factor`` (display scale), ``show`` (a format: ``{}`` is the value times
  ``factor``, ``{key}`` another metric), ``after`` (only when the run is longer, s) and
  ``if_missing`` (``"fail"``, the default, or ``"skip"`` when the metric is absent).

    sc = registry.get("paper");  sc.motion["com_ellipse"]["x"];  sc.checks[0].name
"""

from __future__ import annotations

import functools
import math
import operator
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ifpc import bundled

__all__ = ["Check", "ScenarioDef", "RegistryError", "names", "robots", "get", "lookup", "fill", "leg_length", "folder"]

_OPS = {"<": operator.lt, "<=": operator.le, ">=": operator.ge, ">": operator.gt}
_TOP = {"name", "kind", "robot", "planar", "duration", "dt", "summary", "extends", "motion", "sim", "checks", "notes"}
#: the scenario kinds: a motion on one support foot (ifpc.runtime.planning) or a walk (ifpc.runtime.walking)
KINDS = ("motion", "walk")
_MOTION = {"phases", "steady", "scale", "reference_leg_length", "zmp_margin", "halvings", "com_to_support",
           "com_ellipse", "hands", "swing", "angular_momentum"}
_WALK = {"steps", "step_length", "step_time", "double_time", "lift", "rest"}
_ELLIPSE = {"x", "z", "period", "t0", "ramp_in", "t_stop", "ramp_out"}
_HANDS = {"radius", "period", "t0", "lowest_at_start", "plan_posture"}
_SWING = {"lift", "t0", "t1"}
_SIM = {"settle", "marks", "windows", "servo"}
_SERVO = {"bandwidth_hz", "damping_ratio", "armature", "armature_rule"}
_CHECK = {"name", "metric", "op", "value", "factor", "show", "after", "if_missing"}


class RegistryError(ValueError):
    """A scenario file that is not what the registry expects: one line naming the file and key."""


@dataclass(frozen=True)
class Check:
    """One pass/fail check of a run, evaluated on its metrics."""

    name: str
    metric: str
    op: str
    value: float
    show: str = "{}"
    factor: float = 1.0
    after: float = 0.0
    if_missing: str = "fail"

    def evaluate(self, metrics: dict, duration: float) -> tuple[str, bool, str] | None:
        """(name, passed, shown value), or None when the check does not apply to this run."""
        if duration <= self.after:
            return None
        v = lookup(metrics, self.metric)
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
            return None if self.if_missing == "skip" else (self.name, False, "-")
        flat = {k: x for k, x in metrics.items() if isinstance(x, (int, float)) and not isinstance(x, bool)}
        try:
            shown = self.show.format(v * self.factor, **flat)
        except (KeyError, ValueError, TypeError):
            shown = f"{v * self.factor:g}"
        return self.name, bool(_OPS[self.op](v, self.value)), shown


@dataclass(frozen=True)
class ScenarioDef:
    """A scenario file, merged with the one it extends."""

    name: str
    kind: str
    robot: str
    planar: bool
    duration: float
    dt: float
    summary: str
    motion: dict
    sim: dict
    checks: tuple[Check, ...]
    notes: tuple[str, ...]
    path: Path


def lookup(metrics: dict, path: str):
    """metrics["a"]["b"] for path "a.b"; a key may itself hold dots ("tracking.fx.0-12 s.rms"): the path's
    shortest prefix that names a table is followed first. None if absent."""
    if path in metrics:
        return metrics[path]
    head, _, tail = path.partition(".")
    while tail:
        if head in metrics and isinstance(metrics[head], dict):
            return lookup(metrics[head], tail)
        more, _, tail = tail.partition(".")
        head = f"{head}.{more}"
    return None


_FIELD = re.compile(r"\{([^{}:*]+)(?:\*([0-9.eE+-]+))?(?::([^{}]*))?\}")


def fill(text: str, metrics: dict) -> str | None:
    """`text` with each ``{path*factor:format}`` field replaced by that metric (times factor, formatted);
    None if a field's metric is absent or not a finite number."""
    out, pos = [], 0
    for m in _FIELD.finditer(text):
        v = lookup(metrics, m.group(1).strip())
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            return None
        out += [text[pos:m.start()], format(v * float(m.group(2) or 1.0), m.group(3) or "g")]
        pos = m.end()
    return "".join(out) + text[pos:]


def folder() -> Path:
    """The folder of the scenario files (the checkout's scenarios/, or the installed package's)."""
    return bundled.data_root() / "scenarios"


@functools.cache
def _files() -> dict[str, Path]:
    return {tomllib.loads(p.read_text(encoding="utf-8")).get("name", p.stem): p for p in sorted(folder().glob("*.toml"))}


def names() -> list[str]:
    """Every registered scenario name."""
    return list(_files())


def robots(kind: str = "motion") -> dict[str, str]:
    """scenario name -> the bundled robot it runs on, for every scenario of `kind` that names one."""
    return {n: get(n).robot for n in names() if get(n).robot and get(n).kind == kind}


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _raw(name: str, seen: tuple[str, ...] = ()) -> dict:
    path = _files()[name]
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    parent = data.pop("extends", None)
    if parent is None:
        return data
    if parent not in _files() or parent in seen:
        raise RegistryError(f"{path}: extends: no scenario '{parent}' to extend (or a cycle)")
    return _merge(_raw(parent, seen + (name,)), data)


def _keys(path: Path, where: str, table, allowed: set[str]) -> dict:
    if not isinstance(table, dict):
        raise RegistryError(f"{path}: {where}: expected a table")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise RegistryError(f"{path}: {where}{'.' if where else ''}{unknown[0]}: unknown key (valid: {', '.join(sorted(allowed))})")
    return table


def _check(path: Path, k: int, raw: dict) -> Check:
    _keys(path, f"checks[{k}]", raw, _CHECK)
    missing = [x for x in ("name", "metric", "op", "value") if x not in raw]
    if missing:
        raise RegistryError(f"{path}: checks[{k}].{missing[0]}: missing")
    if raw["op"] not in _OPS:
        raise RegistryError(f"{path}: checks[{k}].op: {raw['op']!r} is not one of {', '.join(_OPS)}")
    if raw.get("if_missing", "fail") not in ("fail", "skip"):
        raise RegistryError(f"{path}: checks[{k}].if_missing: must be 'fail' or 'skip'")
    return Check(**{k2: (float(v) if k2 in ("value", "factor", "after") else v) for k2, v in raw.items()})


@functools.cache
def get(name: str) -> ScenarioDef:
    """The scenario `name`, validated; RegistryError (one line) if the file is malformed, KeyError if unknown."""
    if name not in _files():
        raise KeyError(name)
    data = _raw(name)
    path = _files()[name]
    _keys(path, "", data, _TOP)
    kind = data.get("kind", "motion")
    if kind not in KINDS:
        raise RegistryError(f"{path}: kind: must be one of {', '.join(KINDS)}, got {kind!r}")
    motion = _keys(path, "motion", data.get("motion", {}), _WALK if kind == "walk" else _MOTION)
    if kind == "walk":
        missing = sorted(_WALK - set(motion))
        if missing:
            raise RegistryError(f"{path}: motion.{missing[0]}: missing")
    for key, allowed in (("com_ellipse", _ELLIPSE), ("hands", _HANDS), ("swing", _SWING)):
        if key in motion:
            _keys(path, f"motion.{key}", motion[key], allowed)
    if motion.get("angular_momentum", "zero") not in ("zero", "planned"):
        raise RegistryError(f"{path}: motion.angular_momentum: must be 'zero' or 'planned'")
    if motion.get("scale", "fixed") not in ("fixed", "leg_length"):
        raise RegistryError(f"{path}: motion.scale: must be 'fixed' or 'leg_length'")
    sim = _keys(path, "sim", data.get("sim", {}), _SIM)
    servo = _keys(path, "sim.servo", sim.get("servo", {}), _SERVO)
    if "armature" not in servo and "armature_rule" not in servo:
        raise RegistryError(f"{path}: sim.servo: give armature or armature_rule")
    for key in ("name", "duration", "dt", "planar"):
        if key not in data:
            raise RegistryError(f"{path}: {key}: missing")
    checks = tuple(_check(path, k, c) for k, c in enumerate(data.get("checks", [])))
    return ScenarioDef(name=data["name"], kind=kind, robot=data.get("robot", ""), planar=bool(data["planar"]),
                       duration=float(data["duration"]), dt=float(data["dt"]), summary=data.get("summary", ""),
                       motion=motion, sim=sim, checks=checks, notes=tuple(str(n) for n in data.get("notes", ())),
                       path=path)


def leg_length(model) -> float:
    """The length scale of a scaled scenario: the height of the base frame B above the support sole with
    every joint at zero (the legs straight for the usual zero posture), m."""
    import numpy as np

    pose, _ = model.base_pose(np.zeros(model.nj))
    return float(pose[2, 3])
