"""The SymPy backend: a planar model derived literally by Euler-Lagrange (section 3, eqs. 11-15).

A second derivation, independent of the CasADi spatial recursions (no CasADi here, and no
recursive dynamics algorithm), in the order the data flows:

* `kinematics`: q = (theta, x_RF, z_RF, phi_RF) (eq. 11); every body's CoM (x, z) and pitch
  angle in closed form, from the tree's placements and axes, with exact rational coefficients.
* `trig`: the trigonometric reduction (products of sines and cosines to single ones of angle
  sums, exact) and the C-friendly grouping of an expression by its sines and cosines.
* `lagrange`: T, V and the Euler-Lagrange equations of the extended model (eq. 12): D, vC, g,
  and their blocks D11, D12, D21, D22, vC1, vC2, g1, g2 at xi_RF = dxi_RF = 0 (eqs. 13-15).
* `terms`: the backend's bounds and `build_terms_sympy`, every model term as `build_terms` has it.
* `printer`: `emit_sympy`, sympy.cse and a C99 printer restricted to <math.h>.
* `latex`: `latex_markdown`, the closed-form D21, vC2, g2 as Markdown (docs/sagittal_model.md).
"""

from .latex import latex_markdown
from .printer import emit_sympy
from .terms import build_terms_sympy

__all__ = ["build_terms_sympy", "emit_sympy", "latex_markdown"]
