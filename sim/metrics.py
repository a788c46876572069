"""Metrics of a run from its log: tracking errors per window, ZMP margins, foot tilt and slip, fall, speed."""

from __future__ import annotations

import math

import numpy as np

from ifpc.conventions import polygon_margin

__all__ = ["tracking", "compute_metrics", "TRACKED", "convergence_time"]

#: signal pairs (measured column; the reference column is "<name>_ref") and their units
TRACKED = {
    "com_x": "m", "com_y": "m", "com_z": "m",
    "fx": "N", "fy": "N", "fz": "N", "tx": "N m", "ty": "N m", "tz": "N m",
    "zmp_x": "m", "zmp_y": "m",
}


def _clean(x):
    x = float(x)
    return None if not math.isfinite(x) else x


def tracking(t, ref, meas, window) -> dict:
    """RMS and max |meas - ref| over samples with window[0] <= t < window[1] (NaNs skipped)."""
    t = np.asarray(t, float)
    sel = (t >= window[0]) & (t < window[1])
    e = np.asarray(meas, float)[sel] - np.asarray(ref, float)[sel]
    e = e[np.isfinite(e)]
    if e.size == 0:
        return {"rms": None, "max": None, "n": 0}
    return {"rms": _clean(np.sqrt(np.mean(e**2))), "max": _clean(np.max(np.abs(e))), "n": int(e.size)}


def convergence_time(t, err, threshold, t_start) -> float | None:
    """First time >= t_start after which |err| stays below threshold until the end (None if never)."""
    t = np.asarray(t, float)
    err = np.abs(np.asarray(err, float))
    sel = t >= t_start
    idx = np.nonzero(sel)[0]
    if idx.size == 0:
        return None
    bad = idx[~(err[idx] < threshold)]
    if bad.size == 0:
        return float(t[idx[0]])
    last = bad[-1]
    if last + 1 >= t.size:
        return None
    return float(t[last + 1])


def compute_metrics(log, *, windows, polygons=None, planar: bool, extremities=(), extra=None) -> dict:
    """The metrics.json content.

    ``windows``: {label: (t0, t1)}; ``polygons``: {phase: (K, 2) CCW support polygon in S}
    for the ZMP margin (the log's ``phase`` column picks one per tick; default "single").
    ``extremities``: names with ``<name>_x`` / ``<name>_x_ref`` (…_y, _z) columns.
    """
    t = log["t"]
    out: dict = {"duration": _clean(t[-1]) if t.size else 0.0, "ticks": int(t.size)}
    tr: dict = {}
    names = [n for n in TRACKED if n in log and f"{n}_ref" in log]
    for e in extremities:
        for ax in ("x", "y", "z"):
            n = f"{e}_{ax}"
            if n in log and f"{n}_ref" in log:
                names.append(n)
    for n in names:
        tr[n] = {label: tracking(t, log[f"{n}_ref"], log[n], w) for label, w in windows.items()}
        tr[n]["unit"] = TRACKED.get(n, "m")
    out["tracking"] = tr

    # ZMP distance from RF and margin to the support polygon (signed distance: + inside, - outside)
    zx = log["zmp_x"]
    zy = log["zmp_y"] if "zmp_y" in log else np.zeros_like(zx)
    r = np.hypot(zx, zy)
    out["zmp_peak"] = _peak(t, r)
    if "zmp_x_ref" in log:
        rx = log["zmp_x_ref"]
        ry = log["zmp_y_ref"] if "zmp_y_ref" in log else np.zeros_like(rx)
        out["zmp_peak_ref"] = _peak(t, np.hypot(rx, ry))
    if "zmp_x_ft" in log:
        fy = log["zmp_y_ft"] if "zmp_y_ft" in log else np.zeros_like(zx)
        out["zmp_peak_ft"] = _peak(t, np.hypot(log["zmp_x_ft"], fy))
    if polygons:
        phases = log.columns.get("phase", ["single"] * t.size)
        phase_of = np.array([p if isinstance(p, str) else "single" for p in phases], dtype=object)
        margins = np.full(t.size, np.nan)
        for ph, poly in polygons.items():
            sel = (phase_of == ph) & np.isfinite(zx)
            if not sel.any():
                continue
            poly = np.asarray(poly, dtype=float)
            if planar:  # the sagittal ZMP against the polygon's x extent
                margins[sel] = np.minimum(zx[sel] - poly[:, 0].min(), poly[:, 0].max() - zx[sel])
            else:       # the signed Euclidean distance to the polygon (negative outside)
                margins[sel] = polygon_margin(poly, np.column_stack([zx[sel], zy[sel]]))
        j = int(np.nanargmin(margins)) if np.any(np.isfinite(margins)) else None
        out["zmp_margin_min"] = None if j is None else {"value": _clean(margins[j]), "t": _clean(t[j])}
        for ph in sorted(set(p for p in phases if isinstance(p, str))):
            sel = np.array([p == ph for p in phases]) & np.isfinite(margins)
            if sel.any():
                k = np.nonzero(sel)[0][int(np.argmin(margins[sel]))]
                out[f"zmp_margin_min_{ph}"] = {"value": _clean(margins[k]), "t": _clean(t[k])}
    out["foot_tilt_max_deg"] = _peak(t, log["foot_tilt_deg"])
    out["foot_slip_max"] = _peak(t, log["foot_slip"])
    meta = getattr(log, "meta", {}) or {}
    out["fell"] = bool(meta.get("fell", False) or (("fell" in log) and np.nanmax(log["fell"]) > 0))
    out["t_fall"] = meta.get("t_fall")
    out["stopped"] = meta.get("stopped")
    wall = meta.get("wall_time")
    sim_t = meta.get("sim_time")
    out["wall_time"] = _clean(wall) if wall is not None else None
    out["sim_time"] = _clean(sim_t) if sim_t is not None else None
    out["realtime_factor"] = _clean(sim_t / wall) if wall and sim_t else None
    if extra:
        out.update(extra)
    return out


def _peak(t, x):
    x = np.asarray(x, float)
    if not np.any(np.isfinite(x)):
        return {"value": None, "t": None}
    i = int(np.nanargmax(x))
    return {"value": _clean(x[i]), "t": _clean(t[i])}
