"""Navigation parameters, and the parameter file that holds them: the ``[params]`` table that
``parkour tune`` writes (``best.toml``) and that ``parkour sim --params`` and
``parkour serve --params`` read::

    [params]
    alpha = 5.0            # AGP strip factor α (Algorithm 3)
    replan_every = 1       # [frames] a valid plan may be kept
    plan_window = "all"    # [px] plan around zones this near the robot, or every zone

:class:`Params` is also the parameter space of a sweep or a tuning run
(:mod:`backend.batch.spec`).  A bad file is answered by :class:`ParamFileError` with one
line: the file, where in it, and what is wrong.
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from backend.loop.contract import LoopParams, NavSettings

PositiveInt = Annotated[int, Field(gt=0)]
PositiveFloat = Annotated[float, Field(gt=0)]
#: The sweep-only settings: what a simulated episode needs and a served loop has no use for.
SIM_ONLY = ("mode", "max_frames", "wall_grid")


class ParamFileError(ValueError):
    """A parameter file that cannot be used; the message is one line."""


class Params(BaseModel):
    """Every parameter a configuration may set; absent ones keep the scenario's or the
    navigator's default.

    ``use_global`` False = local-only (no AGP); ``veto`` the navigator's collision veto;
    ``mode`` oracle or pipeline; ``max_frames`` the frame budget; ``alpha`` AGP α (the
    dashboard's bounds, 1–50); ``arrival_radius`` γ [px]; ``wall_grid`` g [px];
    ``replan_every`` [frames] a plan may be kept; ``plan_window`` [px] or "all";
    ``frame_budget_ms`` [ms CPU] per frame, 0 = none; ``rl_filter`` the DQN controller's
    one-step collision filter; ``policy`` its weights file (``parkour train-escape``'s
    ``best.npz``, relative to the working directory; absent = the shipped model).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    use_global: bool | None = None
    veto: bool | None = None
    mode: Literal["oracle", "pipeline"] | None = None
    max_frames: PositiveInt | None = None
    alpha: Annotated[float, Field(ge=1.0, le=50.0)] | None = None
    arrival_radius: Annotated[float, Field(gt=0.0, le=1000.0)] | None = None
    wall_grid: PositiveInt | None = None
    replan_every: PositiveInt | None = None
    plan_window: PositiveFloat | Literal["all"] | None = None
    frame_budget_ms: Annotated[float, Field(ge=0)] | None = None
    rl_filter: bool | None = None
    policy: Annotated[str, Field(min_length=1)] | None = None

    def given(self) -> dict[str, Any]:
        return self.model_dump(exclude_none=True)

    def loop_params(self, base: LoopParams) -> LoopParams:
        """``base`` with this file's α, γ and global-planner switch."""
        given = self.given()
        keys = ("alpha", "arrival_radius", "use_global")
        return replace(base, **{k: given[k] for k in keys if k in given})

    def nav_settings(self, base: NavSettings) -> NavSettings:
        """``base`` with this file's replanning, planning window, CPU budget, RL filter and
        policy."""
        nav, given = base, self.given()
        for name in ("replan_every", "rl_filter", "policy"):
            if name in given:
                nav = replace(nav, **{name: given[name]})
        if "plan_window" in given:
            window = given["plan_window"]
            nav = replace(nav, plan_window=None if window == "all" else window)
        if "frame_budget_ms" in given:
            nav = replace(nav, frame_budget_ms=given["frame_budget_ms"] or None)
        return nav


def error_message(error: Any) -> str:
    msg = str(error["msg"])
    return msg.removeprefix("Value error, ")


def format_error(path: Path | str, exc: ValidationError) -> str:
    """One line: the file, the location of the first error and its message."""
    errors = exc.errors()
    first = errors[0]
    loc = ".".join(str(p) for p in first["loc"] if "-" not in str(p))  # not a validator's name
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    where = f"{loc}: " if loc else ""
    return f"{path}: {where}{error_message(first)}{more}"


def read_toml(path: Path) -> dict[str, Any]:
    """The TOML file as a dict (ParamFileError for a missing, unreadable or malformed file)."""
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ParamFileError(f"{path}: no such file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ParamFileError(f"{path}: not valid TOML: {exc}") from None
    except OSError as exc:
        raise ParamFileError(f"{path}: cannot be read: {exc.strerror or exc}") from None


def load_params(path: Path) -> Params:
    """The ``[params]`` table of a parameter file; a file with anything else, or an unknown
    or invalid parameter, is a :class:`ParamFileError`."""
    data = read_toml(path)
    if set(data) != {"params"} or not isinstance(data["params"], dict):
        raise ParamFileError(f"{path}: a parameter file holds one table, [params]")
    try:
        params = Params.model_validate(data["params"])
    except ValidationError as exc:
        raise ParamFileError(format_error(path, exc)) from None
    if params.policy is not None and not Path(params.policy).is_file():
        raise ParamFileError(f"{path}: policy: no such weights file {params.policy}")
    return params


def dump_params(point: Mapping[str, Any], comment: str) -> str:
    """``point`` (names of :class:`Params`) as a parameter file, under a ``# comment`` line."""
    lines = [f"# {comment}", "[params]"]
    lines += [f"{k} = {json.dumps(v)}" for k, v in sorted(point.items())]
    return "\n".join(lines) + "\n"
