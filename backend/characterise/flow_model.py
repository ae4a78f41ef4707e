"""Fit of the robot's net velocity against the channel's flow, upstream and downstream (paper
Fig. 8G, Eq. ``V_net = v_roll − u_flow``), at one or more field frequencies.

At a field frequency f the robot rolls through the fluid at ``v_roll(f)``, and the flow carries
it at ``c`` × the local flow (:mod:`hardware.sim.robot`: a bead on the floor feels a fraction
of the depth-averaged flow).  The local flow at the robot is ``φ ū``: ū = Q / A the channel's
mean flow speed, set by the pump, and φ the profile at the robot's place (1.5 on the axis of
a plane-Poiseuille channel, about 1 near the middle of a wide, shallow one).  Steered
upstream (s = +1) or downstream (s = −1), its velocity along its heading is::

    V = v_roll(f) − s · c · φ ū

Given samples (V_i [µm/s], ū_i [µm/s], φ_i, s_i, f_i), :func:`fit_flow_model` finds one
v_roll per frequency and one c shared by all (the flow's grip on the bead does not depend on
how fast it spins) by robust linear least squares (soft-L1 loss, so one bad trial does not
drag the fit), and reports ``k = c φ̄``, the slope against the mean flow speed that Fig. 8G
plots (at f = 20, 40 and 60 Hz in the paper).  Pure numpy and scipy; no I/O.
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


def model_velocity(
    mean_speed_um_s: ArrayLike, upstream: ArrayLike, v_roll: float, coupling: float,
    profile: ArrayLike = 1.0,
) -> FloatArray:  # fmt: skip
    """V [µm/s] along the heading: ``v_roll − s c φ ū``, s = +1 upstream, −1 downstream."""
    u = np.asarray(mean_speed_um_s, dtype=np.float64)
    s = np.where(np.asarray(upstream, dtype=bool), 1.0, -1.0)
    return v_roll - s * coupling * np.asarray(profile, dtype=np.float64) * u


@dataclass(frozen=True, slots=True)
class FlowFit:
    """The frequencies [Hz] and v_roll at each [µm/s] (in that order), the coupling c to the
    local flow [-], the mean profile φ̄ [-] and the slope k = c φ̄ against the mean flow speed
    [-], the fit's RMS residual [µm/s], the number of samples, the mean flow speed at which
    upstream motion stalls at each frequency, v_roll / k [µm/s] (None: never), and the
    standard errors of each v_roll [µm/s] and of c [-] (:mod:`backend.characterise.uncertainty`;
    None: the samples cannot tell)."""

    frequencies_hz: tuple[float, ...]
    v_roll_um_s: tuple[float, ...]
    coupling: float
    profile: float
    coupling_mean: float
    rms_um_s: float
    n: int
    stall_um_s: tuple[float | None, ...]
    v_roll_se_um_s: tuple[float | None, ...] = ()
    coupling_se: float | None = None

    def v_roll_at(self, frequency_hz: float) -> float:
        """v_roll [µm/s] fitted at ``frequency_hz`` (KeyError for a frequency not swept)."""
        for f, v in zip(self.frequencies_hz, self.v_roll_um_s, strict=True):
            if f == frequency_hz:
                return v
        raise KeyError(f"no samples at {frequency_hz} Hz")


class FitError(ValueError):
    """The samples cannot determine the model (too few, non-finite, one direction only)."""


def fit_flow_model(
    velocities_um_s: Sequence[float],
    mean_speeds_um_s: Sequence[float],
    upstream: Sequence[bool],
    frequencies_hz: Sequence[float],
    profiles: Sequence[float] | None = None,
) -> FlowFit:
    """One v_roll per frequency and the c that best explain the velocities (φ = 1 when
    ``profiles`` is None); needs ≥ 2 distinct flows (one of them non-zero) and both
    directions at each frequency."""
    v = np.asarray(velocities_um_s, dtype=np.float64)
    u = np.asarray(mean_speeds_um_s, dtype=np.float64)
    up = np.asarray(upstream, dtype=bool)
    phi = np.ones_like(u) if profiles is None else np.asarray(profiles, dtype=np.float64)
    f = np.asarray(frequencies_hz, dtype=np.float64)
    if not (v.ndim == 1 and v.shape == u.shape == up.shape == phi.shape == f.shape):
        raise FitError("velocities, flows, directions, profiles and frequencies must be lists "
                       "of one length")  # fmt: skip
    if not all(np.isfinite(a).all() for a in (v, u, phi, f)):
        raise FitError("velocities, flows, profiles and frequencies must be finite numbers")
    freqs = np.unique(f)
    if not all(up[f == fk].any() and (~up[f == fk]).any() for fk in freqs):
        raise FitError("need samples both upstream and downstream at each frequency")
    if len(np.unique(u)) < 2 or not np.any(u * phi != 0):
        raise FitError("need 2 or more distinct flows, one of them non-zero")
    s = np.where(up, 1.0, -1.0)
    one_hot = (f[:, None] == freqs[None, :]).astype(np.float64)
    design = np.column_stack([one_hot, -s * phi * u])
    x0 = np.linalg.lstsq(design, v, rcond=None)[0]

    def residual(x: FloatArray) -> FloatArray:
        return np.asarray(design @ x - v, dtype=np.float64)

    res = least_squares(residual, x0, loss="soft_l1", f_scale=max(1.0, 0.02 * np.abs(v).max()))
    v_roll, c = tuple(float(x) for x in res.x[:-1]), float(res.x[-1])
    phi_mean = float(np.mean(phi))
    k = c * phi_mean
    rms = float(np.sqrt(np.mean(residual(res.x) ** 2)))
    stall = tuple(vr / k if k > 0 and math.isfinite(vr / k) else None for vr in v_roll)
    keys = tuple(float(fk) for fk in freqs)
    *v_roll_se, c_se = standard_errors(res.jac, residual(res.x))
    return FlowFit(keys, v_roll, c, phi_mean, k, rms, len(v), stall, tuple(v_roll_se), c_se)
