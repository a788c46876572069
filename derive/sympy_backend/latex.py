"""The closed-form D21, vC2 and g2 (eq. 15) of a planar model as Markdown with LaTeX displays.

Rendered through templates/md/sagittal_model.md.jinja: every number, equation and table cell
is decided here, the template only lays them out (docs/sagittal_model.md is its output for
hrp2_sagittal).
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from ifpc.conventions import G0

from ...templates import jinja_env
from ..config import RobotConfig
from ..model import Tree
from ..specs import Derived
from .kinematics import exact

ROW_NAMES = ("x", "z", "pitch")
"""The rows of D21, vC2, g2: the generalized forces (f_x, f_z, tau_y) of (x_RF, z_RF, phi_RF) at RF."""

DEFAULT_COMMAND = "ifpc derive CONFIG --backend sympy --latex PATH"


def _latex_numbers(expr, digits: int = 6):
    reps = {a: sp.Float(float(a), digits) for a in expr.atoms(sp.Number) if a not in (0, 1, -1) and not a.is_Integer}
    return expr.xreplace(reps)


def _display(lhs: str, e, sym_names: dict) -> str:
    """One display equation, long sums broken over aligned lines (two terms a line)."""
    e = _latex_numbers(e)
    terms = e.as_ordered_terms() if isinstance(e, sp.Add) else [e]
    parts = []
    for k, t in enumerate(terms):
        body = sp.latex(t, symbol_names=sym_names)
        if k and not body.startswith("-"):
            body = "+ " + body
        elif body.startswith("-"):
            body = "- " + body[1:].lstrip()
        parts.append(body)
    if len(parts) <= 2:
        return f"$${lhs} = {' '.join(parts)}$$"
    lines = [" ".join(parts[i:i + 2]) for i in range(0, len(parts), 2)]
    return "$$\\begin{aligned}" + lhs + " = {}& " + " \\\\\n&\\quad ".join(lines) + "\\end{aligned}$$"


def _axis(b) -> str:
    """A joint's axis in its body frame as the table shows it: +y, -y (hinges) or the slide direction."""
    if b.kind == "revolute":
        return "+y" if b.axis[1] > 0 else "-y"
    return str(np.round(b.axis, 6).tolist())


def latex_markdown(derived: Derived, tree: Tree, config: RobotConfig, command: str | None = None) -> str:
    """Markdown with the closed-form D21, vC2 and g2 of a planar model (from a SymPy Derived)."""
    terms = {t.name: t for t in derived.terms}
    n = len(tree.joints)
    theta, dtheta = derived.theta, derived.dtheta
    sym_names = {}
    for i in range(n):
        sym_names[theta[i]] = rf"\theta_{{{i}}}"
        sym_names[dtheta[i]] = rf"\dot\theta_{{{i}}}"
    d21 = terms["d21"].outputs[0].expr
    vc2 = terms["vc2"].outputs[0].expr
    g2 = terms["g2"].outputs[0].expr
    joints = []
    for i, j in enumerate(tree.joints):
        b = next(b for b in tree.bodies if b.joint == i)
        joints.append({"index": i, "name": j.name, "kind": j.kind, "axis": _axis(b)})
    return jinja_env().get_template("sagittal_model.md.jinja").render(
        name=config.name,
        command=command or DEFAULT_COMMAND,
        model_file=config.model_path.name,
        support_frame=config.support_frame,
        g0=f"{G0}",
        total_mass=f"{float(sum(exact(b.mass) for b in tree.bodies)):.6g}",
        joints=joints,
        bodies=[{"name": b.name, "mass": f"{b.mass:.6g}", "iyy": f"{b.inertia[1, 1]:.6g}"} for b in tree.bodies],
        d21=[_display(f"D_{{21}}[\\mathrm{{{row}}}, {c}]", d21[r, c], sym_names)
             for r, row in enumerate(ROW_NAMES) for c in range(n)],
        vc2=[_display(f"vC_2[\\mathrm{{{row}}}]", vc2[r], sym_names) for r, row in enumerate(ROW_NAMES)],
        g2=[_display(f"g_2[\\mathrm{{{row}}}]", g2[r], sym_names) for r, row in enumerate(ROW_NAMES)],
    )
