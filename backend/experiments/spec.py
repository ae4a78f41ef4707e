"""A protocol as a declarative file (TOML or JSON), validated by pydantic.

A protocol is a list of trials.  Each trial says which robot to drive (the one nearest a point,
or the robot of the previous trial), where to (targets, visited in order, and operator
waypoints), with which controller and loop parameters, how many times (``repeats``), how long
to rest between repeats with the coils at zero, when a repeat has failed (stop conditions: a
time limit, collisions, the robot lost), and what then (``on_failure``).  Positions are image
pixels [px] (x right, y down), times seconds [s], frequencies [Hz], amplitudes [mT], flows
[µL/min].  Unknown keys are an error, so a typo never silently runs a default.

The batches of trials are those of the paper's Fig. 7 (runs among cells and particles) and
Fig. 8G (a flow per trial, set through :class:`backend.experiments.runner.FlowSetter`).

Two built-in kinds characterise the robot instead (``kind = "speed"``, ``kind = "flow"``;
:mod:`backend.experiments.sweep_run`): speed against the rotation frequency, fitted with its
step-out (Fig. 8D, :class:`SpeedProtocol`), and net velocity against the flow rate, upstream
and downstream, fitted with the flow coupling (Fig. 8G, :class:`FlowProtocol`).  A file
without ``kind`` is a list of trials (``kind = "trials"``).
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import replace
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    TypeAdapter,
    ValidationError,
    field_validator,
    model_validator,
)

from backend.loop.contract import Controller, LoopParams
from backend.loop.status import MAX_AMPLITUDE_MT, MAX_FREQUENCY_HZ

Point = tuple[float, float]
#: The largest protocol the service takes: trials × repeats runs.
MAX_TRIALS = 100
MAX_REPEATS = 1000
MAX_RUNS = 10_000


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class NearestRobot(_Strict):
    """Select the robot (bead) nearest ``at`` [px], as a click on the live view does."""

    rule: Literal["nearest"] = "nearest"
    at: Point


class PreviousRobot(_Strict):
    """Keep the robot of the previous trial (the first trial: the robot selected when the
    protocol starts), re-selected where the tracker last saw it."""

    rule: Literal["previous"] = "previous"


RobotRule = Annotated[NearestRobot | PreviousRobot, Field(discriminator="rule")]


class OnFailure(StrEnum):
    """What a failed repeat (time limit, collisions, robot lost, a fault) leads to:
    ``continue`` with the next repeat, ``retry`` the same repeat (up to ``retries`` more times,
    then continue), ``skip`` the trial's remaining repeats, or ``stop`` the protocol."""

    CONTINUE = "continue"
    RETRY = "retry"
    SKIP = "skip"
    STOP = "stop"


class StopConditions(_Strict):
    """When a repeat fails: after ``time_limit_s`` [s] running by the camera's clock (paused
    time not counted; on an accelerated sim, simulated time), after more than
    ``max_collisions`` collisions of the robot with obstacles
    (:mod:`backend.experiments.watch`; None: no limit), or with the robot lost for more than
    ``lost_robot_frames`` camera frames (None: the runner's setting)."""

    time_limit_s: float = Field(default=60.0, gt=0.0, le=24 * 3600.0)
    max_collisions: int | None = Field(default=None, ge=0, le=100_000)
    lost_robot_frames: int | None = Field(default=None, ge=1, le=10_000)


class TrialParams(_Strict):
    """Loop parameters for the trial; a field left out keeps the rig's value at the time."""

    alpha: float | None = Field(default=None, ge=1.0, le=50.0, description="AGP strip factor α")
    robot_radius: float | None = Field(default=None, gt=0.0, le=500.0, description="R [px]")
    arrival_radius: float | None = Field(default=None, gt=0.0, le=1000.0, description="γ [px]")
    frequency: float | None = Field(default=None, gt=0.0, le=MAX_FREQUENCY_HZ, description="[Hz]")
    amplitude: float | None = Field(default=None, gt=0.0, le=MAX_AMPLITUDE_MT, description="[mT]")
    use_global: bool | None = None

    def applied_to(self, params: LoopParams, controller: Controller | None) -> LoopParams:
        """``params`` with this trial's values (``loop_targets`` off: a repeat ends)."""
        changes = self.model_dump(exclude_none=True)
        if controller is not None:
            changes["controller"] = controller
        return replace(params, loop_targets=False, **changes)


class TrialSpec(_Strict):
    """One trial: the robot (the rule picks it for the trial's first attempt; its later
    repeats and retries keep the robot where the one before left it), targets [px] (visited
    in order; at least one: end a repeat where the next one starts) and waypoints
    [px], the controller (None: the rig's) and parameters, ``repeats``, the rest [s] with the
    coils at zero before each repeat after the first of the protocol, the stop conditions,
    the failure rule and its ``retries``, and the flow [µL/min] to set before it (None: leave
    the flow as it is)."""

    name: str | None = Field(default=None, max_length=80)
    robot: RobotRule = PreviousRobot()
    targets: list[Point] = Field(min_length=1, max_length=100)
    waypoints: list[Point] = Field(default=[], max_length=100)
    controller: Controller | None = None
    params: TrialParams = TrialParams()
    repeats: int = Field(default=1, ge=1, le=MAX_REPEATS)
    rest_s: float = Field(default=0.0, ge=0.0, le=3600.0)
    stop: StopConditions = StopConditions()
    on_failure: OnFailure = OnFailure.CONTINUE
    retries: int = Field(default=1, ge=0, le=100)
    flow_ul_min: float | None = Field(default=None, ge=-10_000.0, le=10_000.0)


class ProtocolSpec(_Strict):
    """A protocol: its name, an optional note, and its trials (run in order)."""

    kind: Literal["trials"] = "trials"
    name: str = Field(min_length=1, max_length=80)
    note: str | None = Field(default=None, max_length=500)
    trials: list[TrialSpec] = Field(min_length=1, max_length=MAX_TRIALS)

    @model_validator(mode="after")
    def _bounded(self) -> ProtocolSpec:
        runs = sum(t.repeats for t in self.trials)
        if runs > MAX_RUNS:
            raise ValueError(f"{runs} repeats in all: at most {MAX_RUNS}")
        return self

    @property
    def n_repeats(self) -> int:
        """Repeats over all trials (retries not counted)."""
        return sum(t.repeats for t in self.trials)

    def uses_flow(self) -> bool:
        return any(t.flow_ul_min is not None for t in self.trials)

    def problems(self, frame_size: tuple[int, int]) -> list[str]:
        """What makes this protocol unusable on a rig whose frame is ``frame_size`` [px]:
        points outside the frame (each named by its field)."""
        width, height = frame_size
        out = []
        for i, trial in enumerate(self.trials):
            points: list[tuple[str, int | None, Point]]
            points = [("targets", j, p) for j, p in enumerate(trial.targets)]
            points += [("waypoints", j, p) for j, p in enumerate(trial.waypoints)]
            if isinstance(trial.robot, NearestRobot):
                points.append(("robot.at", None, trial.robot.at))
            for name, j, (x, y) in points:
                if not (0 <= x < width and 0 <= y < height):
                    where = f"trials[{i}].{name}" + ("" if j is None else f"[{j}]")
                    out.append(f"{where}: ({x:g}, {y:g}) is outside the {width}×{height} px frame")
        return out


Frequency = Annotated[float, Field(gt=0.0, le=MAX_FREQUENCY_HZ, description="[Hz]")]


class _Sweep(_Strict):
    """What both characterisations share: the name, a note, the robot (selected before the
    first step), the field's amplitude B0 [mT], the frames discarded and measured per step (or
    leg), and the rest [s] with the coils at zero before each step after the first."""

    name: str = Field(min_length=1, max_length=80)
    note: str | None = Field(default=None, max_length=500)
    robot: RobotRule = PreviousRobot()
    amplitude_mt: float = Field(default=5.0, gt=0.0, le=MAX_AMPLITUDE_MT, description="[mT]")
    frames: int = Field(default=30, ge=3, le=2000)
    settle_frames: int = Field(default=5, ge=0, le=1000)
    rest_s: float = Field(default=0.0, ge=0.0, le=3600.0)

    @field_validator("frequencies_hz", check_fields=False)
    @classmethod
    def _distinct(cls, values: list[float]) -> list[float]:
        if len(set(values)) < len(values):
            raise ValueError("frequencies must be distinct")
        return values

    def problems(self, frame_size: tuple[int, int]) -> list[str]:
        width, height = frame_size
        if isinstance(self.robot, NearestRobot):
            x, y = self.robot.at
            if not (0 <= x < width and 0 <= y < height):
                return [f"robot.at: ({x:g}, {y:g}) is outside the {width}×{height} px frame"]
        return []


class SpeedProtocol(_Sweep):
    """Speed against the rotation frequency with its step-out (paper Fig. 8D): one step per
    frequency [Hz] (≥ 3 distinct, some beyond the step-out to see it), each rolling the robot
    along ±x toward the frame's middle; fitted with κ and f_so for a bead of ``radius_um``
    [µm] (None: the rig's).  :func:`backend.characterise.speed_sweep.sweep_speed`."""

    kind: Literal["speed"]
    frequencies_hz: list[Frequency] = Field(min_length=3, max_length=50)
    radius_um: float | None = Field(default=None, gt=0.0, le=1000.0, description="R [µm]")

    @property
    def n_steps(self) -> int:
        return len(self.frequencies_hz)


class FlowProtocol(_Sweep):
    """Net velocity against the flow rate, upstream and downstream (paper Fig. 8G): one step
    per flow rate [µL/min] (≥ 2 distinct, one of them non-zero) and field frequency [Hz], each
    setting the pump's rate and rolling the robot upstream then downstream along the flow
    (``axis_deg`` [°]: downstream in the image), recentred when it wandered more than
    ``recentre_px`` [px]; fitted with v_roll per frequency and the flow coupling c.  φ, the
    local flow over the mean at the robot, is ``profile_factor`` (None: the rig's: the
    simulated channel's own, 1 on a real rig).  The pump stops at the end.
    :func:`backend.characterise.flow_sweep.sweep_flow`."""

    kind: Literal["flow"]
    rates_ul_min: list[float] = Field(min_length=2, max_length=50)
    frequencies_hz: list[Frequency] = Field(default=[40.0], min_length=1, max_length=10)
    axis_deg: float = Field(default=0.0, ge=-360.0, le=360.0)
    profile_factor: float | None = Field(default=None, gt=0.0, le=10.0)
    recentre_px: float = Field(default=150.0, gt=0.0, le=10_000.0)

    @field_validator("rates_ul_min")
    @classmethod
    def _rates(cls, values: list[float]) -> list[float]:
        if not all(0.0 <= q <= 10_000.0 for q in values):
            raise ValueError("flow rates must lie in [0, 10000] µL/min")
        if len(set(values)) < 2 or not any(values):
            raise ValueError("need 2 or more distinct flow rates, one of them non-zero")
        return values

    @property
    def n_steps(self) -> int:
        return len(self.rates_ul_min) * len(self.frequencies_hz)


SweepProtocol = SpeedProtocol | FlowProtocol


KINDS = ("trials", "speed", "flow")


def _kind(value: Any) -> Any:
    """The protocol's kind: its ``kind`` key (``trials`` when it has none; another value is
    an error that lists the kinds)."""
    return value.get("kind", "trials") if isinstance(value, dict) else getattr(value, "kind", None)


#: Any protocol, by its ``kind``: trials (the default), or a characterisation.
AnyProtocol = Annotated[
    Annotated[ProtocolSpec, Tag("trials")]
    | Annotated[SpeedProtocol, Tag("speed")]
    | Annotated[FlowProtocol, Tag("flow")],
    Discriminator(_kind),
]
ANY_PROTOCOL: TypeAdapter[AnyProtocol] = TypeAdapter(AnyProtocol)


class ProtocolFileError(ValueError):
    """A protocol file that cannot be read or is invalid (the message names the field)."""


def load_protocol(path: Path) -> AnyProtocol:
    """Read a ``.toml`` or ``.json`` protocol file (:class:`ProtocolFileError` when it cannot
    be used, with every field that is wrong)."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ProtocolFileError(f"{path}: {exc.strerror or exc}") from exc
    try:
        return parse_protocol(text, "toml" if path.suffix.lower() == ".toml" else "json")
    except ProtocolFileError as exc:
        raise ProtocolFileError(f"{path}: {exc}") from exc
    except ValidationError as exc:
        raise ProtocolFileError(f"{path}: {describe(exc)}") from exc


def parse_protocol(text: str, fmt: Literal["toml", "json"]) -> AnyProtocol:
    """A protocol from its file's text: :class:`ProtocolFileError` when it is not valid TOML
    or JSON (with the line), pydantic's ``ValidationError`` naming every wrong field."""
    try:
        data = tomllib.loads(text) if fmt == "toml" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise ProtocolFileError(f"not valid {fmt}: {exc}") from exc
    return ANY_PROTOCOL.validate_python(data)


def describe(exc: ValidationError) -> str:
    """pydantic's errors as one line each: ``trials.0.repeats: Input should be …``."""
    return "; ".join(f"{where(e['loc']) or '(protocol)'}: {e['msg']}" for e in exc.errors())


def where(loc: tuple[int | str, ...] | list[int | str]) -> str:
    """An error's place in the protocol, ``trials.0.repeats``, without the kind that the
    protocol was validated as (pydantic puts it first)."""
    return ".".join(str(p) for p in place(loc))


def place(loc: tuple[int | str, ...] | list[int | str]) -> list[int | str]:
    """:func:`where` as a list of keys and indices."""
    parts = list(loc)
    return parts[1:] if len(parts) > 1 and parts[0] in KINDS else parts
