"""Standard errors of least-squares parameters, for the fits of Fig. 8D and 8G.

From the Jacobian J of the residuals at the solution (scipy's ``least_squares``; with a robust
loss, the Jacobian it returns is already scaled so that JᵀJ approximates the cost's Hessian):
cov = s² (JᵀJ)⁻¹ with s² = Σr² / (n − p), the residual variance; the standard error of each
parameter is the root of its diagonal entry.  None when the samples cannot tell (n ≤ p, a
singular JᵀJ, or a parameter they do not move at all).  Pure numpy; no I/O.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray


def standard_errors(jac: NDArray[np.float64], residuals: NDArray[np.float64]) -> list[float | None]:
    """One standard error per parameter (column of ``jac``), in the parameters' units; None
    for a parameter the samples do not move (a zero column: a step-out beyond every frequency
    swept), the others from the rest of the columns."""
    n, p = jac.shape
    scale = float(np.abs(jac).max()) if jac.size else 0.0
    moved = [k for k in range(p) if float(np.abs(jac[:, k]).max()) > 1e-9 * scale]
    out: list[float | None] = [None] * p
    if n <= len(moved) or not moved:
        return out
    sub = jac[:, moved]
    jtj = sub.T @ sub
    if np.linalg.matrix_rank(jtj) < len(moved):
        return out
    s2 = float(np.sum(residuals**2)) / (n - len(moved))
    diag = np.diag(np.linalg.inv(jtj)) * s2
    for k, d in zip(moved, diag, strict=True):
        out[k] = math.sqrt(d) if math.isfinite(d) and d >= 0 else None
    return out
