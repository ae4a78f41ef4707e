"""``parkour tune SPEC.toml``: Ray Tune with Optuna's TPE sampler (``OptunaSearch``) over the
navigator's parameters.

Each trial runs the training scenes (scenario families × seeds) in its own worker and reports
their :func:`backend.batch.heldout.score` (arrival decides, time to target breaks ties).  The
winner and the defaults are then compared on the *held-out* seeds and families, paired
(:mod:`backend.batch.heldout`), and the winner is written as a parameter file::

    name = "tune-fig6a"
    controller = "rule"
    trials = 40
    seed = 0
    train = { scenarios = ["dense-fixed-target"], seeds = { first = 0, count = 10 } }
    heldout = { scenarios = ["dense-fixed-target", "moving-target"],
                seeds = { first = 1000, count = 50 } }
    [fixed]
    frame_budget_ms = 0
    [space]
    alpha = { low = 2.0, high = 10.0 }
    replan_every = { choices = [1, 5, 10] }
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from backend.batch.executor import Executor
from backend.batch.heldout import HeldOut, compare, play, score
from backend.batch.jobs import run_episode
from backend.batch.spec import (
    Choices,
    ControllerName,
    Range,
    SceneSet,
    SpecError,
    check_space,
    read_toml,
)
from backend.param_file import Params, PositiveInt, dump_params, format_error


class TuneSpec(BaseModel):
    """A validated tune file (see the module docstring)."""

    model_config = ConfigDict(extra="forbid")
    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9._-]+$")]
    controller: ControllerName = "rule"
    trials: PositiveInt
    seed: int = 0
    train: SceneSet
    heldout: SceneSet
    fixed: Params = Params()
    space: Annotated[dict[str, Range | Choices], Field(min_length=1)]

    _space = field_validator("space")(lambda space: check_space(space))


def load_tune(path: Path) -> TuneSpec:
    try:
        return TuneSpec.model_validate(read_toml(path))
    except ValidationError as exc:
        raise SpecError(format_error(path, exc)) from None


def trial(config: dict[str, Any]) -> dict[str, float]:
    """One Tune trial: the training scenes in this worker, one score."""
    spec = TuneSpec.model_validate(config["spec"])
    point = {**spec.fixed.given(), **{k: v for k, v in config.items() if k != "spec"}}
    return score([run_episode(j) for j in play(spec.controller, point, spec.train)])


def optuna_space(spec: TuneSpec) -> dict[str, Any]:
    import optuna

    out: dict[str, Any] = {}
    for name, d in sorted(spec.space.items()):
        if isinstance(d, Choices):
            out[name] = optuna.distributions.CategoricalDistribution(d.choices)
        elif d.integer:
            out[name] = optuna.distributions.IntDistribution(int(d.low), int(d.high), log=d.log)
        else:
            out[name] = optuna.distributions.FloatDistribution(d.low, d.high, log=d.log)
    return out


@dataclass(frozen=True, slots=True)
class TuneResult:
    best: dict[str, Any]
    train_score: dict[str, float]
    trials: int
    heldout: HeldOut


def run_tune(spec: TuneSpec, out: Path, ex: Executor) -> TuneResult:
    """Tune on the training scenes, then compare winner and defaults on the held-out ones."""
    from ray import tune
    from ray.tune.search.optuna import OptunaSearch

    search = OptunaSearch(optuna_space(spec), metric="score", mode="max", seed=spec.seed)
    tuner = tune.Tuner(
        tune.with_resources(trial, {"cpu": 1}),
        param_space={"spec": spec.model_dump(mode="json")},
        tune_config=tune.TuneConfig(
            search_alg=search, num_samples=spec.trials, max_concurrent_trials=ex.cpus
        ),
        run_config=tune.RunConfig(
            name=spec.name, storage_path=str((out / "ray").resolve()), verbose=0
        ),
    )
    grid = tuner.fit()
    best = grid.get_best_result(metric="score", mode="max")
    if best.config is None or best.metrics is None:
        raise RuntimeError(f"no trial of {spec.name} reported a score: {best.error}")
    params = {k: v for k, v in best.config.items() if k != "spec"}
    winner = {**spec.fixed.given(), **params}
    held = compare(ex, spec.controller, winner, spec.fixed.given(), spec.heldout)
    metrics = {k: float(best.metrics[k]) for k in ("cfa", "ttt", "score")}
    return TuneResult(winner, metrics, len(grid), held)


def params_toml(result: TuneResult) -> str:
    """The winner as a parameter file (``[params]``, names of :class:`Params`)."""
    return dump_params(
        result.best, "parkour tune: the winner on the training scenes (see report.md)"
    )


def report(spec: TuneSpec, r: TuneResult) -> str:
    return "\n".join([
        f"# Tune {spec.name}", "",
        f"{r.trials} trials (OptunaSearch, seed {spec.seed}) on {spec.train.scenarios} × "
        f"{spec.train.seeds.count} seeds; controller `{spec.controller}`.", "",
        "Winner: " + ", ".join(f"`{k}={v}`" for k, v in sorted(r.best.items())),
        f"(training score {r.train_score['score']:.4f}).", "",
        *r.heldout.markdown(spec.heldout, "winner"),
    ])  # fmt: skip
