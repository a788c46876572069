"""Plots in the style of the paper's Figs. 5-10, the Markdown report and the one-screen summary."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["plot_all", "write_report", "summary_lines"]

_REF = dict(color="k", ls="--", lw=1.2, label="desired")
_MEAS = dict(color="tab:red", lw=1.0, label="measured (contacts)")
_FT = dict(color="tab:blue", lw=0.7, alpha=0.7, label="measured (ankle F/T)")


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _fig(plt, title, ylabel):
    fig, ax = plt.subplots(figsize=(7.5, 3.4), dpi=110)
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    return fig, ax


def _save(fig, out: Path, name: str, files: list):
    fig.tight_layout()
    path = out / name
    fig.savefig(path)
    files.append(name)
    import matplotlib.pyplot as plt
    plt.close(fig)


def _marks(ax, marks):
    for tm, label in marks:
        ax.axvline(tm, color="0.6", lw=0.8, ls=":")
        ax.text(tm, 1.0, f" {label}", transform=ax.get_xaxis_transform(), fontsize=7, va="top", color="0.4")


def plot_all(log, out: Path, *, hands=(), sole=None, polygons=None, marks=(), planar=True, swing=None) -> list[str]:
    """Write the PNG figures into ``out``; returns their file names.

    ``hands``: extremity names with ``<name>_z``/``_z_ref``/``_vz``/``_vz_ref`` columns;
    ``sole``: the support sole (an :class:`ifpc.conventions.Sole`: the ZMP plot's edges);
    ``polygons``: {phase: (K, 2)} for the ZMP path plot; ``marks``: [(t, label)] vertical lines;
    ``swing``: name of a swing-foot extremity with ``<name>_z`` columns.
    """
    plt = _plt()
    out = Path(out)
    files: list[str] = []
    t = log["t"]

    def pair(name, title, ylabel, fname, scale=1.0, ft=None):
        if name not in log:
            return
        fig, ax = _fig(plt, title, ylabel)
        if f"{name}_ref" in log:
            ax.plot(t, scale * log[f"{name}_ref"], **_REF)
        if f"{name}_cmd" in log:
            ax.plot(t, scale * log[f"{name}_cmd"], color="0.55", lw=0.7, label="commanded (uF + g2)")
        ax.plot(t, scale * log[name], **_MEAS)
        if ft and ft in log:
            ax.plot(t, scale * log[ft], **_FT)
        _marks(ax, marks)
        ax.legend(fontsize=8, loc="best")
        _save(fig, out, fname, files)

    # Fig. 5 and 6: hand height and vertical velocity (in B)
    if hands:
        for key, title, unit, fname in (("z", "Fig. 5 - vertical hand position (in B)", "z [m]", "fig5_hand_z.png"),
                                        ("vz", "Fig. 6 - vertical hand velocity (in B)", "dz/dt [m/s]", "fig6_hand_vz.png")):
            fig, ax = _fig(plt, title, unit)
            for k, h in enumerate(hands):
                if f"{h}_{key}" not in log:
                    continue
                suffix = f" {h}" if len(hands) > 1 else ""
                if f"{h}_{key}_ref" in log:
                    ax.plot(t, log[f"{h}_{key}_ref"], color="k", ls="--", lw=1.2 if k == 0 else 0.8,
                            label=f"desired{suffix}")
                ax.plot(t, log[f"{h}_{key}"], lw=1.0, label=f"measured{suffix}")
            _marks(ax, marks)
            ax.legend(fontsize=8, loc="best")
            _save(fig, out, fname, files)

    # Fig. 7-9: ground wrench about RF
    pair("fx", "Fig. 7 - ground reaction force, x (about RF, S axes)", "fx [N]", "fig7_fx.png", ft="fx_ft")
    pair("fz", "Fig. 8 - ground reaction force, z", "fz [N]", "fig8_fz.png", ft="fz_ft")
    pair("ty", "Fig. 9 - ground reaction torque about y (about RF)", "ty [N m]", "fig9_ty.png", ft="ty_ft")
    if not planar:
        pair("fy", "ground reaction force, y", "fy [N]", "fig_fy.png", ft="fy_ft")
        pair("tx", "ground reaction torque about x (about RF)", "tx [N m]", "fig_tx.png", ft="tx_ft")

    # Fig. 10: ZMP with the foot edges
    axes = ("x",) if planar else ("x", "y")
    for ax_name in axes:
        name = f"zmp_{ax_name}"
        if name not in log:
            continue
        fig, ax = _fig(plt, f"Fig. 10 - ZMP {ax_name} relative to RF, foot edges dotted", f"ZMP {ax_name} [cm]")
        if f"{name}_ref" in log:
            ax.plot(t, 100 * log[f"{name}_ref"], **_REF)
        ax.plot(t, 100 * log[name], **_MEAS)
        if f"{name}_ft" in log:
            ax.plot(t, 100 * log[f"{name}_ft"], **_FT)
        if sole is not None:
            lo, hi = (sole.x_back, sole.x_front) if ax_name == "x" else (sole.y_right, sole.y_left)
            for v, lab in ((hi, "front" if ax_name == "x" else "left"), (lo, "back" if ax_name == "x" else "right")):
                ax.axhline(100 * v, color="tab:green", ls=":", lw=1.2)
                ax.text(t[0], 100 * v, f" sole {lab}", fontsize=7, color="tab:green", va="bottom")
        for v in (3.5, -3.5):
            ax.axhline(v, color="0.5", ls="-.", lw=0.6)
        ax.text(t[-1], 3.5, "paper: 3.5 cm ", fontsize=7, color="0.4", ha="right", va="bottom")
        _marks(ax, marks)
        ax.legend(fontsize=8, loc="lower right")
        _save(fig, out, f"fig10_zmp_{ax_name}.png", files)

    # ZMP path in the ground plane with the support polygon (3D)
    if not planar and "zmp_y" in log and polygons:
        fig, ax = plt.subplots(figsize=(5.5, 5), dpi=110)
        for ph, poly in polygons.items():
            p = np.vstack([poly, poly[:1]])
            ax.plot(100 * p[:, 0], 100 * p[:, 1], lw=1.0, label=f"support polygon ({ph})")
        if "zmp_x_ref" in log:
            ax.plot(100 * log["zmp_x_ref"], 100 * log["zmp_y_ref"], "k--", lw=1.0, label="desired ZMP")
        ax.plot(100 * log["zmp_x"], 100 * log["zmp_y"], color="tab:red", lw=0.8, label="measured ZMP")
        if "com_y" in log:
            ax.plot(100 * log["com_x"], 100 * log["com_y"], color="tab:purple", lw=0.8, label="CoM ground projection")
        ax.set_aspect("equal")
        ax.set_xlabel("x [cm] (S)")
        ax.set_ylabel("y [cm] (S)")
        ax.set_title("ZMP path and support polygons", fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
        _save(fig, out, "zmp_path.png", files)

    # CoM path (x-z) and CoM vs time
    if "com_x" in log:
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8), dpi=110, gridspec_kw=dict(width_ratios=(1, 1.6)))
        if "com_x_ref" in log:
            a1.plot(100 * log["com_x_ref"], 100 * log["com_z_ref"], "k--", lw=1.0, label="desired")
        a1.plot(100 * log["com_x"], 100 * log["com_z"], color="tab:red", lw=0.8, label="measured")
        a1.set_xlabel("CoM x [cm] (S)")
        a1.set_ylabel("CoM z [cm] (S)")
        a1.set_aspect("equal", adjustable="datalim")
        a1.set_title("CoM path (Fig. 4)", fontsize=10)
        a1.grid(True, alpha=0.3)
        a1.legend(fontsize=8)
        comps = ("x", "z") if planar else ("x", "y", "z")
        for c in comps:
            base = log[f"com_{c}"][0]
            if f"com_{c}_ref" in log:
                a2.plot(t, 100 * (log[f"com_{c}_ref"] - base), ls="--", lw=1.0, color="k")
            a2.plot(t, 100 * (log[f"com_{c}"] - base), lw=0.9, label=f"{c} (dashed: desired)")
        a2.set_xlabel("t [s]")
        a2.set_ylabel("CoM - CoM(0) [cm]")
        a2.grid(True, alpha=0.3)
        a2.legend(fontsize=8)
        _marks(a2, marks)
        _save(fig, out, "com_path.png", files)

    # foot: tilt and slip (and the swing foot height)
    fig, ax = _fig(plt, "support foot tilt and slip", "tilt [deg]")
    ax.plot(t, log["foot_tilt_deg"], color="tab:orange", lw=0.9, label="tilt [deg]")
    ax2 = ax.twinx()
    ax2.plot(t, 1000 * log["foot_slip"], color="tab:gray", lw=0.9, label="slip [mm]")
    ax2.set_ylabel("slip [mm]")
    ax.legend(fontsize=8, loc="upper left")
    ax2.legend(fontsize=8, loc="upper right")
    _marks(ax, marks)
    _save(fig, out, "foot_tilt_slip.png", files)
    if swing and f"{swing}_z" in log:
        pair(f"{swing}_z", f"{swing} height (S)", "z [m]", "swing_foot_z.png")
    return files


def _f(x, fmt="{:.4g}"):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return fmt.format(x)


def write_report(out: Path, *, title: str, description: str, metrics: dict, figures: list[str],
                 notes: list[str] = (), checks: list[tuple[str, bool, str]] = (), faults: list[str] = ()) -> Path:
    """report.md: what was run (and the faults injected), pass/fail checks, metrics tables, notes and the figures."""
    out = Path(out)
    lines = [f"# {title}", "", description, ""]
    if faults:
        lines += ["## Faults injected", ""] + [f"- {f}" for f in faults] + [""]
    if checks:
        lines += ["## Checks", "", "| check | result | value |", "| --- | --- | --- |"]
        for name, ok, value in checks:
            lines.append(f"| {name} | {'PASS' if ok else 'FAIL'} | {value} |")
        lines.append("")
    lines += ["## Run", "", "| quantity | value |", "| --- | --- |"]
    pk = metrics.get("zmp_peak", {})
    pr = metrics.get("zmp_peak_ref", {})
    rows = [
        ("simulated time [s]", _f(metrics.get("sim_time"), "{:.3f}")),
        ("wall time [s]", _f(metrics.get("wall_time"), "{:.2f}")),
        ("real-time factor", _f(metrics.get("realtime_factor"), "{:.1f}x")),
        ("fell", str(metrics.get("fell")) + ("" if metrics.get("t_fall") is None
                                             else f" at t = {_f(metrics['t_fall'], '{:.3f}')} s")),
        ("peak desired abs(ZMP - RF) [cm]", f"{_f(_cm(pr.get('value')), '{:.2f}')} at t = {_f(pr.get('t'), '{:.2f}')} s"),
        ("peak measured abs(ZMP - RF) [cm]", f"{_f(_cm(pk.get('value')), '{:.2f}')} at t = {_f(pk.get('t'), '{:.2f}')} s"),
    ]
    if metrics.get("zmp_margin_min"):
        m = metrics["zmp_margin_min"]
        rows.append(("smallest measured ZMP margin to the support edges [cm]",
                     f"{_f(_cm(m.get('value')), '{:.2f}')} at t = {_f(m.get('t'), '{:.2f}')} s"))
    rows.append(("max support foot tilt [deg]", _f(metrics.get("foot_tilt_max_deg", {}).get("value"), "{:.3f}")))
    rows.append(("max support foot slip [mm]", _f(_mm(metrics.get("foot_slip_max", {}).get("value")), "{:.3f}")))
    for k, v in metrics.items():
        if k.startswith("extra_"):
            rows.append((k[6:].replace("_", " "), _f(v) if not isinstance(v, str) else v))
    for a, b in rows:
        lines.append(f"| {a} | {b} |")
    lines.append("")
    tr = metrics.get("tracking", {})
    if tr:
        wins = [w for w in next(iter(tr.values())) if w != "unit"]
        lines += ["## Tracking errors (measured - desired)", "",
                  "| signal | unit | " + " | ".join(f"RMS {w} | max {w}" for w in wins) + " |",
                  "| --- | --- | " + " | ".join("--- | ---" for _ in wins) + " |"]
        for name, d in tr.items():
            cells = []
            for w in wins:
                cells += [_f(d[w]["rms"]), _f(d[w]["max"])]
            lines.append(f"| {name} | {d['unit']} | " + " | ".join(cells) + " |")
        lines.append("")
    if notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in notes] + [""]
    if figures:
        lines += ["## Figures", ""]
        for f in figures:
            lines += [f"![{f}]({f})", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path


def _cm(x):
    return None if x is None else 100 * x


def _mm(x):
    return None if x is None else 1000 * x


def summary_lines(title: str, metrics: dict, checks=(), out=None) -> list[str]:
    """The one-screen summary printed at the end of a run."""
    pk = metrics.get("zmp_peak", {})
    pr = metrics.get("zmp_peak_ref", {})
    lines = [f"{title}: {_f(metrics.get('sim_time'), '{:.2f}')} s simulated in {_f(metrics.get('wall_time'), '{:.2f}')} s "
             f"({_f(metrics.get('realtime_factor'), '{:.1f}')}x real time), fell: {metrics.get('fell')}"
             + ("" if metrics.get("t_fall") is None else f" at t = {_f(metrics['t_fall'], '{:.3f}')} s")]
    lines.append(f"  peak |ZMP - RF|: desired {_f(_cm(pr.get('value')), '{:.2f}')} cm, measured {_f(_cm(pk.get('value')), '{:.2f}')} cm"
                 + (f"; min margin {_f(_cm(metrics['zmp_margin_min']['value']), '{:.2f}')} cm" if metrics.get("zmp_margin_min") else ""))
    lines.append(f"  support foot: max tilt {_f(metrics.get('foot_tilt_max_deg', {}).get('value'), '{:.3f}')} deg, "
                 f"max slip {_f(_mm(metrics.get('foot_slip_max', {}).get('value')), '{:.3f}')} mm")
    tr = metrics.get("tracking", {})
    for name, d in tr.items():
        parts = [f"{w} rms {_f(v['rms'], '{:.3g}')} max {_f(v['max'], '{:.3g}')}" for w, v in d.items() if w != "unit" and v["n"]]
        if parts:
            lines.append(f"  {name:<16} [{d['unit']}] " + "; ".join(parts))
    for name, ok, value in checks:
        lines.append(f"  [{'PASS' if ok else 'FAIL'}] {name}: {value}")
    if out is not None:
        lines.append(f"  wrote {out}/ (log.csv, metrics.json, report.md, figures)")
    return lines
