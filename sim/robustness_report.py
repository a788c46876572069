"""The outputs of a robustness campaign (:func:`ifpc.sim.robustness.run_campaign`): robustness.json,
robustness.md (every table has an IFPC and a baseline column) and push_tolerance.png (a polar plot of
the largest survived push impulse by direction, one panel per moment)."""

from __future__ import annotations

import json
import math
from pathlib import Path

__all__ = ["write_outputs", "summary_lines", "cell"]

PLOT = "push_tolerance.png"
_ANGLE = {"+x": 0.0, "+y": 90.0, "-x": 180.0, "-y": 270.0}


def _value(axis: dict, x: float | None, c: dict) -> str:
    """A magnitude of an axis of campaign ``c`` in its units (pushes also as the CoM velocity change J / m)."""
    kind = axis["kind"]
    if x is None:
        return "-"
    if kind == "push":
        return f"{x:.1f} N s ({x / c['mass']:.2f} m/s)"
    if kind == "mass":
        return f"{axis['sign'] * x:+.2f}"
    if kind == "com":
        return f"{axis['sign'] * x * 100:+.1f} cm"
    if kind == "delay":
        return f"{int(x)} ({int(x) * c['control_dt'] * 1000:g} ms)"
    return f"{x:.2g} rad"


def cell(axis: dict, res: dict, c: dict) -> str:
    """One table cell: the largest survived magnitude and the smallest that fell (or 'whole range')."""
    if res["whole_range"]:
        return f">= {_value(axis, res['bound'], c)} (survives the whole range)"
    if res["survived"] is None:
        return f"< {_value(axis, res['fell'], c)} (falls at the floor)"
    return f"{_value(axis, res['survived'], c)}; falls at {_value(axis, res['fell'], c)}"


def _tables(c: dict) -> list[str]:
    ctrl = c["controllers"]
    head = [f"| {' | '.join(['fault'] + [ctrl[k] for k in ctrl])} |", "| --- " * (1 + len(ctrl)) + "|"]
    out = []
    pushes = [a for a in c["axes"] if a["kind"] == "push"]
    if pushes:
        out += ["## Push tolerance", "",
                f"Largest survived impulse on the base body ({pushes[0]['push_duration']:g} s constant force), "
                "N s, with the CoM velocity change it would give the free robot (J / m); then the smallest impulse "
                "that fell.", ""]
        if c["planar"]:
            out += [f"`{c['scenario']}` is planar (x-z sagittal model): only +-x pushes exist; y has no degree "
                    "of freedom.", ""]
        for m in c["moments"]:
            out += [f"### t = {m['t']:g} s: {m['what']}", ""] + head
            for a in pushes:
                if a["moment"] == m["t"]:
                    d = a["label"].split()[1]
                    out.append(f"| push {d} | " + " | ".join(cell(a, a["results"][k], c) for k in ctrl) + " |")
            out.append("")
    rest = [a for a in c["axes"] if a["kind"] != "push"]
    if rest:
        out += ["## Model and sensing errors", "",
                "Mass error: link masses and inertias x (1 + F); base CoM: the base link's CoM moved along x; delay: "
                f"control periods of {c['control_dt'] * 1000:g} ms; noise: encoder sigma, rates from the noisy encoders "
                "(unfiltered backward difference), seed 0. The baseline reads no measurement: delay and noise cannot "
                "reach it.", ""] + head
        for a in rest:
            out.append(f"| {a['label']} | " + " | ".join(cell(a, a["results"][k], c) for k in ctrl) + " |")
        out.append("")
    return out


def _markdown(c: dict, command: str | None) -> str:
    kind = "quick" if c["quick"] else "full"
    p = c["plan"]
    lines = [f"# ifpc robustness {c['scenario']} ({c['robot']}, {c['mass']:.1f} kg): {kind} campaign", ""]
    if command:
        lines += [f"Reproduce: `{command}`", ""]
    lines += [
        f"{c['runs']} runs in {c['wall_time']:.0f} s wall ({c['probe_wall_time']:.0f} s of runs), {c.get('executor', '')}.",
        "",
        "Each number is found by bisection over one fault family, assuming survival is monotone in its magnitude: "
        "the search bound first, then halving [largest survived, smallest fallen] down to the tolerance. A run "
        "survives when the harness's fall detection (CoM below 60 % of its initial height, base tilt over 45 deg, "
        f"or a diverged state) never fires: push runs go on {p['recovery']:g} s after the push, the other faults run "
        f"{c['static_duration']:g} s of the scenario. IFPC is the controller tracking the scenario's motion; the "
        "baseline holds the initial posture with the joint servos alone (no motion, no measurement read"
        + ("; Talos stands on both feet throughout, while IFPC is on one foot from t = 2 s" if c["scenario"] ==
           "talos-one-foot" else "") + ").",
        "",
        "Fault-free runs: " + ", ".join(f"{c['controllers'][k]} {'FELL' if r['fell'] else 'stands'}"
                                        for k, r in c["nominal"].items()) + ".",
        "",
    ]
    lines += _tables(c)
    if any(a["kind"] == "push" for a in c["axes"]):
        lines += [f"![push tolerance]({PLOT})", ""]
    return "\n".join(lines)


def _plot(c: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    moments = c["moments"]
    fig, axs = plt.subplots(1, len(moments), subplot_kw={"projection": "polar"}, figsize=(4.2 * len(moments), 4.8),
                            dpi=110, squeeze=False)
    rmax = 1.1 * max(r["survived"] or 0.0 for a in c["axes"] if a["kind"] == "push" for r in a["results"].values())
    styles = {"ifpc": dict(color="tab:red", marker="o"), "hold": dict(color="tab:blue", marker="s")}
    spread = {"ifpc": -0.05, "hold": 0.05}  # rad: the two controllers' rays side by side (two directions only)
    for ax, m in zip(axs[0], moments):
        pushes = [a for a in c["axes"] if a["kind"] == "push" and a["moment"] == m["t"]]
        order = sorted(pushes, key=lambda a: _ANGLE[a["label"].split()[1]])
        theta = np.radians([_ANGLE[a["label"].split()[1]] for a in order])
        for k, label in c["controllers"].items():
            r = [a["results"][k]["survived"] or 0.0 for a in order]
            if len(order) > 2:
                ax.plot(np.append(theta, theta[0]), np.append(r, r[0]), lw=1.2, label=label, **styles[k])
                th = theta
            else:
                th = theta + spread[k]
                ax.plot(th, r, ls="none", ms=7, label=label, **styles[k])
                for t, v in zip(th, r):
                    ax.plot([t, t], [0, v], color=styles[k]["color"], lw=1.5)
            for a, t, v in zip(order, th, r):
                if a["results"][k]["whole_range"]:
                    ax.annotate(">=", (t, v), fontsize=7, color=styles[k]["color"])
        ax.set_thetagrids([0, 90, 180, 270], ["+x", "+y", "-x", "-y"])
        ax.set_title(f"t = {m['t']:g} s: {m['what']}", fontsize=8, pad=14)
        ax.set_rlabel_position(135)
        ax.set_rmax(rmax or 1.0)
    handles, labels = axs[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, loc="lower center", ncol=len(labels))
    fig.suptitle(f"{c['scenario']}: largest survived push impulse [N s] on the base body, by direction", fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 0.95))
    fig.savefig(path)
    plt.close(fig)


def write_outputs(c: dict, out, command: str | None = None) -> list[Path]:
    """robustness.json, robustness.md and (with push axes) push_tolerance.png in ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "robustness.json", out / "robustness.md"]
    files[0].write_text(json.dumps({**c, "command": command}, indent=2, default=_json_default))
    files[1].write_text(_markdown(c, command))
    if any(a["kind"] == "push" for a in c["axes"]):
        _plot(c, out / PLOT)
        files.append(out / PLOT)
    return files


def summary_lines(c: dict) -> list[str]:
    """What the command prints: one line per axis, IFPC then baseline."""
    kind = "quick" if c["quick"] else "full"
    lines = [f"ifpc robustness {c['scenario']} ({kind}): {c['runs']} runs in {c['wall_time']:.0f} s"]
    if c["planar"]:
        lines.append("  planar scenario: pushes along +-x only (no y degree of freedom)")
    for a in c["axes"]:
        cells = "; ".join(f"{c['controllers'][k].split()[0]} {cell(a, a['results'][k], c)}" for k in a["results"])
        lines.append(f"  {a['label']:<28} {cells}")
    return lines


def _json_default(o):
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if hasattr(o, "item"):
        return o.item()
    return str(o)
