"""A characterisation's report: parameters from the fits (slope = κ·2πR and its error),
the points as CSV and Parquet typed by column, and the figure; a list of trials still gets
its success-rate report."""

from __future__ import annotations

import csv
import io
import math
import time
from typing import Literal

import pyarrow.parquet as pq
import pytest

from backend.characterise.flow_model import fit_flow_model, model_velocity
from backend.characterise.speed_model import SpeedFit
from backend.experiments import report as trials_report
from backend.experiments.progress import ProtocolProgress, ProtocolRecord, ProtocolState
from backend.experiments.spec import ANY_PROTOCOL
from backend.experiments.sweep_report import (
    SweepReport,
    figure,
    report_of,
    sweep_figure,
    to_csv,
    to_parquet,
)
from backend.experiments.sweep_result import (
    FlowPoint,
    FlowResult,
    SpeedPoint,
    SpeedResult,
    flow_parameters,
    speed_parameters,
    value,
)


def progress(kind: str, n: int) -> ProtocolProgress:
    return ProtocolProgress(id=3, kind=kind, name="x", state=ProtocolState.COMPLETED,  # type: ignore[arg-type]
                            started_at=time.time(), n_trials=1, n_repeats=n, done=n)  # fmt: skip


def test_speed_parameters_carry_the_slope_and_its_error() -> None:
    fit = SpeedFit(kappa=0.06, step_out_hz=60.0, top_speed_um_s=113.1, rms_um_s=1.0, n=8,
                   kappa_se=0.001, step_out_se_hz=0.5)  # fmt: skip
    params = speed_parameters(fit, radius_um=5.0)
    slope = next(p for p in params if p.name == "slope")
    assert slope.value == pytest.approx(0.06 * 2 * math.pi * 5.0)
    assert slope.stderr == pytest.approx(0.001 * 2 * math.pi * 5.0)
    assert value(params, "step_out") == 60.0
    with pytest.raises(KeyError):
        value(params, "v_roll", 40.0)


def flow_result() -> FlowResult:
    points = []
    legs: tuple[Literal["upstream", "downstream"], ...] = ("upstream", "downstream")
    for u in (0.0, 300.0, 600.0):
        for leg in legs:
            v = float(model_velocity([u], [leg == "upstream"], 100.0, 0.13, 1.5)[0])
            points.append(FlowPoint(rate_ul_min=u / 555.6, mean_speed_um_s=u, frequency_hz=40.0,
                                    leg=leg, heading_rad=0.0, velocity_um_s=v, profile=1.5,
                                    frames=10))  # fmt: skip
    fit = fit_flow_model([p.velocity_um_s for p in points], [p.mean_speed_um_s for p in points],
                         [p.leg == "upstream" for p in points], [40.0] * 6, [1.5] * 6)  # fmt: skip
    return FlowResult(points=points, parameters=flow_parameters(fit), rms_um_s=fit.rms_um_s)


def test_a_flow_report_exports_its_points_typed_and_draws_its_fit() -> None:
    result = flow_result()
    assert value(result.parameters, "coupling") == pytest.approx(0.13)
    assert value(result.parameters, "v_roll", 40.0) == pytest.approx(100.0)
    spec = ANY_PROTOCOL.validate_python({"kind": "flow", "name": "x", "rates_ul_min": [0, 1]})
    record = ProtocolRecord(spec=spec, progress=progress("flow", 3), result=result)
    report = report_of(record)
    assert isinstance(report, SweepReport) and report.kind == "flow"
    rows = list(csv.DictReader(io.StringIO(to_csv(report))))
    assert len(rows) == 6 and rows[0]["protocol_id"] == "3" and rows[0]["leg"] == "upstream"
    table = pq.read_table(io.BytesIO(to_parquet(report)))
    assert str(table.schema.field("frames").type) == "int64"
    assert str(table.schema.field("leg").type) == "string"
    assert table.column("velocity_um_s").to_pylist()[1] == pytest.approx(100.0)  # no flow: v_roll
    svg = figure(report, result, "svg")
    assert svg.startswith(b"<?xml") and b"c = 0.13" in svg  # the fit in the title
    assert figure(report, result, "pdf").startswith(b"%PDF")


def test_a_speed_report_without_a_fit_still_draws_its_points() -> None:
    points = [SpeedPoint(frequency_hz=f, heading_rad=0.0, speed_um_s=2 * f, frames=10)
              for f in (10.0, 20.0)]  # fmt: skip
    result = SpeedResult(radius_um=5.0, points=points, fit_error="need speeds at 3 or more")
    spec = ANY_PROTOCOL.validate_python({"kind": "speed", "name": "x",
                                         "frequencies_hz": [10, 20, 30]})  # fmt: skip
    record = ProtocolRecord(spec=spec, progress=progress("speed", 3), result=result)
    report = report_of(record)
    assert isinstance(report, SweepReport) and report.parameters == []
    assert report.fit_error == "need speeds at 3 or more"
    assert figure(report, result, "png").startswith(b"\x89PNG")


def test_a_list_of_trials_gets_its_success_rates() -> None:
    spec = ANY_PROTOCOL.validate_python({"name": "x", "trials": [{"targets": [[1, 1]]}]})
    p = progress("trials", 1).model_copy(update={"done": 0})
    report = report_of(ProtocolRecord(spec=spec, progress=p))
    assert isinstance(report, trials_report.Report) and report.overall.n == 0
    assert to_csv(report).startswith("protocol_id,trial,")


def test_a_name_in_characters_the_font_lacks_still_draws() -> None:
    result = SpeedResult(radius_um=5.0)
    assert sweep_figure(result, "svg", "protocol 1: \U00064e88").startswith(b"<?xml")
