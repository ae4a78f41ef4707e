"""Standard errors of least-squares parameters, for the fits of Fig. 8D and 8G.

From the Jacobian J of the residuals at the solution (scipy's ``least_squares``; with a robust
loss, the Jacobian it returns is already scaled so that JᵀJ approximates the cost's Hessian):
cov = s² (JᵀJ)⁻¹ with s² = Σr² / (n − p), the residual variance; the standard error of each
parameter is the root of its diagonal entry.  None when the samples cannot tell (n ≤ p, or a
singular JᵀJ).  Pure numpy; no I/O.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray


def standard_errors(jac: NDArray[np.float64], residuals: NDArray[np.float64]) -> list[float | None]:
    """One standard error per parameter (column of ``jac``), in the parameters' units."""
    n, p = jac.shape
    if n <= p:
        return [None] * p
    s2 = float(np.sum(residuals**2)) / (n - p)
    jtj = jac.T @ jac
    if np.linalg.matrix_rank(jtj) < p:
        return [None] * p
    diag = np.diag(np.linalg.inv(jtj)) * s2
    return [math.sqrt(d) if math.isfinite(d) and d >= 0 else None for d in diag]
