"""The sweep file of ``parkour sweep SPEC.toml``, validated with pydantic.

A sweep is scenario families × controllers × (a parameter grid × random draws) × seeds::

    name = "fig6a-alpha"
    scenarios = ["dense-fixed-target", "moving-target"]
    controllers = ["rule", "rl"]
    seeds = { first = 0, count = 50 }      # or a list: seeds = [0, 1, 2]

    [fixed]                                # held for every configuration
    frame_budget_ms = 0                    # 0 = no CPU budget per frame

    [grid]                                 # every combination
    alpha = [4.0, 6.0, 8.0]
    replan_every = [1, 10]

    [random]                               # draws, the same for every scenario and controller
    draws = 8
    seed = 0
    params.arrival_radius = { low = 10.0, high = 30.0 }
    params.plan_window = { choices = [300.0, 600.0, "all"] }

    [heldout]                              # optional: the best configuration against the
    seeds = { first = 1000, count = 50 }   # defaults on seeds (and families) it never saw

The parameters are those of :class:`backend.param_file.Params` (units in its docstring).  A bad file
is answered by :class:`SpecError` with one line: the file, where in it, and what is wrong.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from backend import param_file
from backend.param_file import (
    ParamFileError,
    Params,
    PositiveInt,
    error_message,
    format_error,
)

ControllerName = Literal["none", "rule", "rl"]


class SpecError(ValueError):
    """A sweep or tune file that cannot be run; the message is one line."""


PARAM_NAMES = tuple(Params.model_fields)
#: Parameters a random draw may sample from a range (the others take ``choices``).
NUMERIC = {
    "max_frames",
    "alpha",
    "arrival_radius",
    "wall_grid",
    "replan_every",
    "plan_window",
    "frame_budget_ms",
}


def check_param(name: str, value: Any) -> Any:
    """``value`` validated as parameter ``name`` (ValueError naming the parameter)."""
    if name not in Params.model_fields:
        raise ValueError(f"unknown parameter {name!r}; known: {', '.join(PARAM_NAMES)}")
    try:
        return getattr(Params.model_validate({name: value}), name)
    except ValidationError as exc:
        raise ValueError(f"{name} = {value!r}: {error_message(exc.errors()[0])}") from None


def check_space(params: dict[str, Range | Choices]) -> dict[str, Range | Choices]:
    """Every drawn parameter known, ranges only for numbers, every value valid."""
    for name, dist in params.items():
        if isinstance(dist, Range):
            if name not in NUMERIC:
                raise ValueError(f"{name} takes choices = [...], not a range")
            check_param(name, dist.low)
            check_param(name, dist.high)
        else:
            for value in dist.choices:
                check_param(name, value)
    return params


def check_scenarios(names: list[str]) -> list[str]:
    from backend.scenarios.registry import SCENARIOS

    for name in names:
        if name not in SCENARIOS:
            raise ValueError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}")
    return names


class Seeds(BaseModel):
    model_config = ConfigDict(extra="forbid")
    first: Annotated[int, Field(ge=0)] = 0
    count: PositiveInt

    def values(self) -> list[int]:
        return list(range(self.first, self.first + self.count))


class SceneSet(BaseModel):
    """Scenario families × seeds (a tuning run's training or held-out scenes)."""

    model_config = ConfigDict(extra="forbid")
    scenarios: Annotated[list[str], Field(min_length=1)]
    seeds: Seeds

    _check = field_validator("scenarios")(lambda names: check_scenarios(names))


class Range(BaseModel):
    """A uniform draw in [low, high] (``log``: log-uniform; ``integer``: rounded)."""

    model_config = ConfigDict(extra="forbid")
    low: float
    high: float
    log: bool = False
    integer: bool = False

    @model_validator(mode="after")
    def _ordered(self) -> Range:
        if not self.low < self.high:
            raise ValueError(f"low ({self.low}) must be below high ({self.high})")
        if self.log and self.low <= 0:
            raise ValueError("a log range needs low > 0")
        return self

    def draw(self, rng: np.random.Generator) -> float | int:
        if self.log:
            x = float(np.exp(rng.uniform(np.log(self.low), np.log(self.high))))
        else:
            x = float(rng.uniform(self.low, self.high))
        return int(round(x)) if self.integer else x


class Choices(BaseModel):
    model_config = ConfigDict(extra="forbid")
    choices: Annotated[list[Any], Field(min_length=1)]

    def draw(self, rng: np.random.Generator) -> Any:
        return self.choices[int(rng.integers(len(self.choices)))]


class RandomDraws(BaseModel):
    model_config = ConfigDict(extra="forbid")
    draws: PositiveInt
    seed: int = 0
    params: Annotated[dict[str, Range | Choices], Field(min_length=1)]

    _known = field_validator("params")(lambda params: check_space(params))

    def points(self) -> list[dict[str, Any]]:
        rng = np.random.default_rng(self.seed)
        return [
            {k: check_param(k, d.draw(rng)) for k, d in sorted(self.params.items())}
            for _ in range(self.draws)
        ]


class HeldOutSeeds(BaseModel):
    """``[heldout]`` of a sweep: after it, its best configuration and the defaults both play
    these seeds (of ``scenarios``, default the sweep's own), paired."""

    model_config = ConfigDict(extra="forbid")
    seeds: Seeds
    scenarios: Annotated[list[str], Field(min_length=1)] | None = None

    _check = field_validator("scenarios")(lambda names: names and check_scenarios(names))


class SweepSpec(BaseModel):
    """A validated sweep file (see the module docstring)."""

    model_config = ConfigDict(extra="forbid")
    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9._-]+$")]
    scenarios: Annotated[list[str], Field(min_length=1)]
    controllers: Annotated[list[ControllerName], Field(min_length=1)] = ["rule"]
    seeds: Seeds | Annotated[list[Annotated[int, Field(ge=0)]], Field(min_length=1)]
    fixed: Params = Params()
    grid: dict[str, Annotated[list[Any], Field(min_length=1)]] = {}
    random: RandomDraws | None = None
    heldout: HeldOutSeeds | None = None

    _scenarios = field_validator("scenarios")(lambda names: check_scenarios(names))

    def heldout_scenes(self) -> SceneSet | None:
        """The held-out scenes (the sweep's families unless the table names others)."""
        if self.heldout is None:
            return None
        return SceneSet(
            scenarios=self.heldout.scenarios or self.scenarios, seeds=self.heldout.seeds
        )

    @field_validator("grid")
    @classmethod
    def _grid(cls, grid: dict[str, list[Any]]) -> dict[str, list[Any]]:
        return {k: [check_param(k, v) for v in values] for k, values in grid.items()}

    @model_validator(mode="after")
    def _disjoint(self) -> SweepSpec:
        drawn = set(self.random.params) if self.random else set()
        for name in sorted(set(self.grid) & drawn):
            raise ValueError(f"{name} is both in [grid] and in [random.params]")
        for name in sorted(set(self.fixed.given()) & (set(self.grid) | drawn)):
            raise ValueError(f"{name} is both fixed and swept")
        if self.heldout is not None:
            both = sorted(set(self.seed_list()) & set(self.heldout.seeds.values()))
            if both:
                raise ValueError(f"heldout.seeds overlap the sweep's seeds (seed {both[0]})")
        return self

    def seed_list(self) -> list[int]:
        return self.seeds.values() if isinstance(self.seeds, Seeds) else list(self.seeds)

    def points(self) -> list[dict[str, Any]]:
        """The parameter sets swept over (fixed ∪ one grid point ∪ one random draw)."""
        keys = list(self.grid)
        grid = [
            dict(zip(keys, combo, strict=True))
            for combo in itertools.product(*(self.grid[k] for k in keys))
        ]
        draws = self.random.points() if self.random else [{}]
        return [{**self.fixed.given(), **g, **d} for g in grid for d in draws]


def read_toml(path: Path) -> dict[str, Any]:
    """The TOML file as a dict (SpecError for a missing or malformed file)."""
    try:
        return param_file.read_toml(path)
    except ParamFileError as exc:
        raise SpecError(str(exc)) from None


def load_sweep(path: Path) -> SweepSpec:
    """The validated sweep file at ``path`` (SpecError with one line otherwise)."""
    try:
        return SweepSpec.model_validate(read_toml(path))
    except ValidationError as exc:
        raise SpecError(format_error(path, exc)) from None
