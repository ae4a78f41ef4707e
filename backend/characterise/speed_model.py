"""Fit of the rolling speed against the field's rotation frequency (paper Fig. 8D).

The model is the one the simulator uses (:func:`hardware.sim.robot.rolling_speed`): below the
step-out frequency f_so the bead follows the field, ``v = κ · 2πR · f``; above it the mean
rotation rate follows the Adler equation, ``f_eff = f − √(f² − f_so²)``.  Given measured
speeds v_i [µm/s] at frequencies f_i [Hz] and the bead radius R [µm], :func:`fit_speed_model`
finds κ (the wall-coupling coefficient, the paper's α in ``v_roll = α(2πRf)``) and f_so by
robust least squares (soft-L1 loss, so one bad trial does not drag the fit).  Pure numpy and
scipy; no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from backend.characterise.uncertainty import standard_errors

FloatArray = NDArray[np.float64]


def model_speed(f_hz: ArrayLike, kappa: float, step_out_hz: float, radius_um: float) -> FloatArray:
    """Rolling speed [µm/s] at frequencies ``f_hz`` [Hz] (Adler step-out above ``step_out_hz``)."""
    f = np.abs(np.asarray(f_hz, dtype=np.float64))
    f_eff = np.where(f <= step_out_hz, f, f - np.sqrt(np.maximum(f * f - step_out_hz**2, 0.0)))
    return kappa * 2.0 * math.pi * radius_um * f_eff


@dataclass(frozen=True, slots=True)
class SpeedFit:
    """κ [-], step-out frequency f_so [Hz], the top speed v(f_so) [µm/s], the fit's RMS
    residual [µm/s], the number of samples it used, and the standard errors of κ [-] and f_so
    [Hz] (:mod:`backend.characterise.uncertainty`; None: the samples cannot tell)."""

    kappa: float
    step_out_hz: float
    top_speed_um_s: float
    rms_um_s: float
    n: int
    kappa_se: float | None = None
    step_out_se_hz: float | None = None


#: The paper's Fig. 8D (the sim's ``characterisation`` preset): a 10 µm bead reaching about
#: 130 µm/s at its step-out near 60 Hz.  κ [-], f_so [Hz], R [µm].
FIG_8D_KAPPA, FIG_8D_STEP_OUT_HZ, FIG_8D_RADIUS_UM = 130.0 / (2 * math.pi * 5.0 * 60.0), 60.0, 5.0


class FitError(ValueError):
    """The samples cannot determine the model (too few, non-finite, or no rise and fall)."""


def fit_speed_model(
    frequencies_hz: Sequence[float], speeds_um_s: Sequence[float], radius_um: float
) -> SpeedFit:
    """κ and f_so that best explain ``speeds_um_s`` at ``frequencies_hz`` for a bead of
    ``radius_um``.  Needs ≥ 3 finite samples at distinct positive frequencies."""
    f = np.asarray(frequencies_hz, dtype=np.float64)
    v = np.asarray(speeds_um_s, dtype=np.float64)
    if f.shape != v.shape or f.ndim != 1:
        raise FitError("frequencies and speeds must be two lists of the same length")
    if not (np.isfinite(f).all() and np.isfinite(v).all()):
        raise FitError("frequencies and speeds must be finite numbers")
    if not (math.isfinite(radius_um) and radius_um > 0):
        raise FitError(f"the bead radius must be a positive number of µm, not {radius_um}")
    if len(np.unique(f[f > 0])) < 3:
        raise FitError("need speeds at 3 or more distinct positive frequencies")
    peak = int(np.argmax(v))
    f_so0 = float(f[peak]) if v[peak] > 0 else float(f.max())
    rising = (f > 0) & (f <= f_so0)
    kappa0 = float(np.median(v[rising] / (2 * math.pi * radius_um * f[rising])))
    x0 = np.array([max(kappa0, 1e-6), max(f_so0, 1e-3)])

    def residual(x: FloatArray) -> FloatArray:
        return model_speed(f, float(x[0]), float(x[1]), radius_um) - v

    res = least_squares(residual, x0, bounds=([0.0, 1e-3], [np.inf, np.inf]), loss="soft_l1")
    kappa, f_so = float(res.x[0]), float(res.x[1])
    rms = float(np.sqrt(np.mean(residual(res.x) ** 2)))
    top = float(model_speed(np.array([f_so]), kappa, f_so, radius_um)[0])
    kappa_se, f_so_se = standard_errors(res.jac, residual(res.x))
    return SpeedFit(kappa, f_so, top, rms, len(f), kappa_se, f_so_se)
