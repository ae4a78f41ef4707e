"""A characterisation's report (paper Fig. 8D and 8G): the fitted parameters with their
standard errors, the points as CSV and Parquet, and the figure for a paper (SVG, PDF, or any
format matplotlib writes), drawn from a :class:`~backend.experiments.sweep_result.SweepResult`.
``parkour characterise`` writes its files with the same functions.

The speed figure is the measured speed against the rotation frequency with the fitted
rolling model and its step-out (Fig. 8D); the flow figure is the net velocity against the
mean flow speed ū = Q/A, upstream (filled, solid) and downstream (hollow, dashed), with the
fitted lines ``V = v_roll(f) ∓ c φ ū`` at each frequency (Fig. 8G).
"""

from __future__ import annotations

import csv
import io
from typing import TYPE_CHECKING, Literal

from pydantic import BaseModel, ConfigDict

from backend.characterise.flow_model import model_velocity
from backend.characterise.speed_model import model_speed
from backend.experiments import report as trials_report
from backend.experiments.progress import ProtocolRecord
from backend.experiments.sweep_result import (
    FlowPoint,
    FlowResult,
    Parameter,
    SpeedPoint,
    SpeedResult,
    SweepResult,
    value,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes

Cell = str | int | float | bool | None


class SweepReport(BaseModel):
    """A characterisation protocol's report: its state, kind, the points as rows (the
    columns of :func:`columns`), the fitted parameters with their standard errors (empty:
    not fitted, ``fit_error`` says why) and the fit's RMS residual [µm/s]."""

    model_config = ConfigDict(extra="forbid")

    protocol_id: int
    name: str
    state: str
    kind: Literal["speed", "flow"]
    rows: list[dict[str, Cell]]
    parameters: list[Parameter]
    rms_um_s: float | None
    fit_error: str | None


AnyReport = trials_report.Report | SweepReport


def columns(kind: Literal["speed", "flow"]) -> tuple[str, ...]:
    point = SpeedPoint if kind == "speed" else FlowPoint
    return tuple(point.model_fields)


def rows(result: SweepResult, protocol_id: int | None = None) -> list[dict[str, Cell]]:
    """The points as rows, with the protocol's id first when given."""
    first: dict[str, Cell] = {} if protocol_id is None else {"protocol_id": protocol_id}
    return [{**first, **p.model_dump()} for p in result.points]


def report_of(record: ProtocolRecord) -> AnyReport:
    """The report of any protocol: a list of trials' success rates, or a characterisation's."""
    result, p = record.result, record.progress
    if result is None:
        return trials_report.build_report(record)
    return SweepReport(
        protocol_id=p.id, name=p.name, state=str(p.state), kind=result.kind,
        rows=rows(result, p.id), parameters=result.parameters, rms_um_s=result.rms_um_s,
        fit_error=result.fit_error,
    )  # fmt: skip


def to_csv(report: AnyReport) -> str:
    if isinstance(report, trials_report.Report):
        return trials_report.to_csv(report)
    return _csv(report.rows, ("protocol_id", *columns(report.kind)))


def points_csv(result: SweepResult) -> str:
    """The points alone as CSV (``parkour characterise --out``)."""
    return _csv(rows(result), columns(result.kind))


def _csv(table: list[dict[str, Cell]], names: tuple[str, ...]) -> str:
    out = io.StringIO()
    writer = csv.DictWriter(out, names, lineterminator="\n")
    writer.writeheader()
    for row in table:
        writer.writerow({k: "" if v is None else v for k, v in row.items()})
    return out.getvalue()


def to_parquet(report: AnyReport) -> bytes:
    """The rows as one Parquet table (pyarrow), typed by column."""
    if isinstance(report, trials_report.Report):
        return trials_report.to_parquet(report)
    import pyarrow as pa
    import pyarrow.parquet as pq

    ints, strings = {"protocol_id", "frames"}, {"leg"}
    schema = pa.schema([
        (c, pa.int64() if c in ints else pa.string() if c in strings else pa.float64())
        for c in ("protocol_id", *columns(report.kind))
    ])  # fmt: skip
    sink = io.BytesIO()
    pq.write_table(pa.Table.from_pylist(report.rows, schema=schema), sink)
    return sink.getvalue()


def figure(report: AnyReport, result: SweepResult | None, fmt: str) -> bytes:
    """The protocol's figure: a list of trials' (:func:`backend.experiments.report.figure`)
    or the characterisation's (:func:`sweep_figure`)."""
    if isinstance(report, trials_report.Report) or result is None:
        assert isinstance(report, trials_report.Report)
        return trials_report.figure(report, fmt)
    return sweep_figure(result, fmt, f"protocol {report.protocol_id}: {report.name}")


def sweep_figure(result: SweepResult, fmt: str, title: str = "") -> bytes:
    """The characterisation's figure in ``fmt`` (``svg``, ``pdf``, ``png``)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.5, 3.8), layout="constrained")
    ax = fig.subplots()
    if isinstance(result, SpeedResult):
        _speed_axes(ax, result)
    else:
        _flow_axes(ax, result)
    fit = _fit_line(result.parameters)
    fig.suptitle("\n".join(t for t in (title, fit) if t), fontsize=8)
    return trials_report.save(fig, fmt, dpi=110)


def _fit_line(parameters: list[Parameter]) -> str:
    """The whole sweep's parameters, ``κ = 0.069 ± 0.001 [-]``, in one line."""
    shown = [p for p in parameters if p.frequency_hz is None and p.name != "profile"]
    return ", ".join(f"{p.symbol} = {p.value:.4g}" + ("" if p.stderr is None else
                     f" ± {p.stderr:.2g}") + ("" if p.unit == "-" else f" {p.unit}")
                     for p in shown)  # fmt: skip


def _speed_axes(ax: Axes, result: SpeedResult) -> None:
    import numpy as np

    f = np.array([p.frequency_hz for p in result.points])
    ax.plot(f, [p.speed_um_s for p in result.points], "o", label="measured")
    if result.parameters and len(f):
        kappa, f_so = value(result.parameters, "kappa"), value(result.parameters, "step_out")
        grid = np.linspace(0.0, f.max() * 1.05, 200)
        ax.plot(grid, model_speed(grid, kappa, f_so, result.radius_um), "-", label="fit")
        ax.axvline(f_so, ls=":", c="grey")
    ax.set(xlabel="rotation frequency f [Hz]", ylabel="speed [µm/s]")
    ax.legend(fontsize=7)


def _flow_axes(ax: Axes, result: FlowResult) -> None:
    import numpy as np
    from matplotlib import rcParams

    colours = rcParams["axes.prop_cycle"].by_key()["color"]
    freqs = sorted({p.frequency_hz for p in result.points})
    top = max((p.mean_speed_um_s for p in result.points), default=1.0)
    grid = np.linspace(0.0, top * 1.05, 100)
    for k, f in enumerate(freqs):
        colour = colours[k % len(colours)]
        for leg, marker, style in (("upstream", "o", "-"), ("downstream", "s", "--")):
            legs = [p for p in result.points if p.leg == leg and p.frequency_hz == f]
            face = colour if leg == "upstream" else "none"
            ax.plot([p.mean_speed_um_s for p in legs], [p.velocity_um_s for p in legs], marker,
                    c=colour, mfc=face, ms=4, label=f"{f:g} Hz {leg}")  # fmt: skip
            if result.parameters:
                v_roll = value(result.parameters, "v_roll", f)
                c, phi = value(result.parameters, "coupling"), value(result.parameters, "profile")
                line = model_velocity(grid, np.full(grid.shape, leg == "upstream"), v_roll, c, phi)
                ax.plot(grid, line, style, c=colour, lw=1)
    ax.axhline(0.0, ls=":", c="grey")
    ax.set(xlabel="mean flow speed ū = Q/A [µm/s]",
           ylabel="net velocity along heading [µm/s]")  # fmt: skip
    ax.legend(fontsize=6, ncol=2)
