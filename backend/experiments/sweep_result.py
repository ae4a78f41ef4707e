"""A characterisation protocol's results (paper Fig. 8D and 8G) as typed records, filed with
the protocol and served with its report: every point measured, and the fitted parameters with
their standard errors (:mod:`backend.characterise.uncertainty`).

The speed sweep's parameters are κ [-] (the wall coupling, the paper's α in
``v = α·2πR·f``), the slope dv/df = κ·2πR [µm/s per Hz], the step-out frequency f_so [Hz]
and the top speed v(f_so) [µm/s]; the flow sweep's are the flow coupling c [-], the slope
k = c·φ̄ against the mean flow speed [-], the mean profile φ̄ [-], and at each frequency
v_roll [µm/s] and the mean flow speed at which upstream motion stalls [µm/s].
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict

from backend.characterise.flow_model import FlowFit
from backend.characterise.flow_sweep import FlowSample
from backend.characterise.speed_model import SpeedFit
from backend.characterise.speed_sweep import SpeedSample


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Parameter(_Model):
    """One fitted parameter: its name, symbol, value and standard error (None: not
    estimated, or derived without one) in ``unit``, and the frequency [Hz] it belongs to
    (None: the whole sweep's)."""

    name: str
    symbol: str
    value: float
    stderr: float | None = None
    unit: str
    frequency_hz: float | None = None


class SpeedPoint(_Model):
    """One step: frequency [Hz], heading [rad], speed [µm/s], frames fitted."""

    frequency_hz: float
    heading_rad: float
    speed_um_s: float
    frames: int


class FlowPoint(_Model):
    """One leg: rate [µL/min], mean flow speed ū [µm/s], frequency [Hz], the leg, heading
    [rad], net velocity along it [µm/s], the profile φ at the robot [-], frames fitted."""

    rate_ul_min: float
    mean_speed_um_s: float
    frequency_hz: float
    leg: Literal["upstream", "downstream"]
    heading_rad: float
    velocity_um_s: float
    profile: float
    frames: int


class SpeedResult(_Model):
    """The speed sweep: the bead radius R [µm] of the fit, the points, the parameters (empty
    until fitted), the fit's RMS residual [µm/s], and why it could not be fitted."""

    kind: Literal["speed"] = "speed"
    radius_um: float
    points: list[SpeedPoint] = []
    parameters: list[Parameter] = []
    rms_um_s: float | None = None
    fit_error: str | None = None


class FlowResult(_Model):
    """The flow sweep: the points, the parameters (empty until fitted), the fit's RMS
    residual [µm/s], and why it could not be fitted."""

    kind: Literal["flow"] = "flow"
    points: list[FlowPoint] = []
    parameters: list[Parameter] = []
    rms_um_s: float | None = None
    fit_error: str | None = None


SweepResult = SpeedResult | FlowResult


def speed_point(s: SpeedSample) -> SpeedPoint:
    return SpeedPoint(frequency_hz=s.frequency_hz, heading_rad=s.heading,
                      speed_um_s=s.speed_um_s, frames=s.frames)  # fmt: skip


def flow_point(s: FlowSample) -> FlowPoint:
    return FlowPoint(
        rate_ul_min=s.rate_ul_min, mean_speed_um_s=s.mean_speed_um_s,
        frequency_hz=s.frequency_hz, leg="upstream" if s.upstream else "downstream",
        heading_rad=s.heading, velocity_um_s=s.velocity_um_s, profile=s.profile, frames=s.frames,
    )  # fmt: skip


def _scaled(se: float | None, factor: float) -> float | None:
    return None if se is None else se * abs(factor)


def speed_parameters(fit: SpeedFit, radius_um: float) -> list[Parameter]:
    circumference = 2.0 * math.pi * radius_um
    return [
        Parameter(name="kappa", symbol="κ", value=fit.kappa, stderr=fit.kappa_se, unit="-"),
        Parameter(name="slope", symbol="dv/df", value=fit.kappa * circumference,
                  stderr=_scaled(fit.kappa_se, circumference), unit="µm/s per Hz"),
        Parameter(name="step_out", symbol="f_so", value=fit.step_out_hz,
                  stderr=fit.step_out_se_hz, unit="Hz"),
        Parameter(name="top_speed", symbol="v(f_so)", value=fit.top_speed_um_s, unit="µm/s"),
    ]  # fmt: skip


def flow_parameters(fit: FlowFit) -> list[Parameter]:
    out = [
        Parameter(name="coupling", symbol="c", value=fit.coupling, stderr=fit.coupling_se,
                  unit="-"),
        Parameter(name="slope", symbol="k = c·φ̄", value=fit.coupling_mean,
                  stderr=_scaled(fit.coupling_se, fit.profile), unit="-"),
        Parameter(name="profile", symbol="φ̄", value=fit.profile, unit="-"),
    ]  # fmt: skip
    ses = fit.v_roll_se_um_s or (None,) * len(fit.frequencies_hz)
    for f, v, se, stall in zip(fit.frequencies_hz, fit.v_roll_um_s, ses, fit.stall_um_s,
                               strict=True):  # fmt: skip
        out.append(Parameter(name="v_roll", symbol="v_roll", value=v, stderr=se, unit="µm/s",
                             frequency_hz=f))  # fmt: skip
        if stall is not None:
            out.append(Parameter(name="stall", symbol="ū_stall", value=stall, unit="µm/s",
                                 frequency_hz=f))  # fmt: skip
    return out


def value(parameters: list[Parameter], name: str, frequency_hz: float | None = None) -> float:
    """The value of the parameter ``name`` (at ``frequency_hz``); KeyError when there is none."""
    for p in parameters:
        if p.name == name and p.frequency_hz == frequency_hz:
            return p.value
    raise KeyError(name)
