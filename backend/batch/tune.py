"""``parkour tune SPEC.toml``: Ray Tune with Optuna's TPE sampler (``OptunaSearch``) over the
navigator's parameters.

Each trial runs the training scenes (scenario families × seeds) in its own worker and reports
``score`` = collision-free arrival rate − 10⁻⁴ · (mean frames to target of the collision-free
arrivals ÷ frame budget): arrival decides, and time to target only breaks ties, since one
more arrival is worth at least 1/n > 10⁻⁴.  The winner and the defaults are then both played
on the *held-out* seeds and families, paired episode by episode (exact McNemar test on the
discordant pairs), and the winner is written as a parameter file::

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

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from backend.batch.executor import Executor
from backend.batch.jobs import EpisodeOutcome, run_episode
from backend.batch.spec import (
    Choices,
    ControllerName,
    Range,
    Seeds,
    SpecError,
    check_scenarios,
    check_space,
    read_toml,
)
from backend.batch.sweep import make_job
from backend.param_file import Params, PositiveInt, format_error

TIE_WEIGHT = 1e-4


class SceneSet(BaseModel):
    model_config = ConfigDict(extra="forbid")
    scenarios: Annotated[list[str], Field(min_length=1)]
    seeds: Seeds

    _check = field_validator("scenarios")(lambda names: check_scenarios(names))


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


def play(controller: str, point: dict[str, Any], scenes: SceneSet) -> list[Any]:
    """The jobs of one parameter set on a scene set, by scenario then seed."""
    return [make_job(s, controller, point, seed) for s in scenes.scenarios
            for seed in scenes.seeds.values()]  # fmt: skip


def score(outcomes: list[EpisodeOutcome]) -> dict[str, float]:
    """Collision-free arrival rate, mean frames to target of those, and the tuned score."""
    ok = [o for o in outcomes if o.collision_free_arrival]
    rate = len(ok) / len(outcomes)
    budget = max(int(o.params["max_frames"]) for o in outcomes)
    ttt = float(np.mean([o.frames_to_target for o in ok])) if ok else float(budget)
    return {"cfa": rate, "ttt": ttt, "score": rate - TIE_WEIGHT * ttt / budget}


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
    heldout_best: dict[str, float]
    heldout_default: dict[str, float]
    only_best: int  # held-out episodes only the winner got through collision-free
    only_default: int
    p_value: float


def run_tune(spec: TuneSpec, out: Path, ex: Executor) -> TuneResult:
    """Tune on the training scenes, then compare winner and defaults on the held-out ones."""
    from ray import tune
    from ray.tune.search.optuna import OptunaSearch
    from scipy.stats import binomtest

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
    a = ex.map(run_episode, play(spec.controller, winner, spec.heldout))
    b = ex.map(run_episode, play(spec.controller, spec.fixed.given(), spec.heldout))
    pairs = [(x.collision_free_arrival, y.collision_free_arrival)
             for x, y in zip(a, b, strict=True)]  # fmt: skip
    only_a = sum(x and not y for x, y in pairs)
    only_b = sum(y and not x for x, y in pairs)
    p = binomtest(only_a, only_a + only_b).pvalue if only_a + only_b else 1.0
    metrics = {k: float(best.metrics[k]) for k in ("cfa", "ttt", "score")}
    return TuneResult(winner, metrics, len(grid), score(a), score(b), only_a, only_b, float(p))


def params_toml(result: TuneResult) -> str:
    """The winner as a parameter file (``[params]``, names of :class:`Params`)."""
    lines = ["# parkour tune: the winner on the training scenes (see report.md)", "[params]"]
    lines += [f"{k} = {json.dumps(v)}" for k, v in sorted(result.best.items())]
    return "\n".join(lines) + "\n"


def report(spec: TuneSpec, r: TuneResult) -> str:
    def row(label: str, s: dict[str, float]) -> str:
        return f"| {label} | {s['cfa']:.3f} | {s['ttt']:.1f} |"

    n = len(spec.heldout.scenarios) * spec.heldout.seeds.count
    return "\n".join([
        f"# Tune {spec.name}", "",
        f"{r.trials} trials (OptunaSearch, seed {spec.seed}) on {spec.train.scenarios} × "
        f"{spec.train.seeds.count} seeds; controller `{spec.controller}`.", "",
        "Winner: " + ", ".join(f"`{k}={v}`" for k, v in sorted(r.best.items())),
        f"(training score {r.train_score['score']:.4f}).", "",
        f"Held-out: {spec.heldout.scenarios} × seeds {spec.heldout.seeds.first}…"
        f"{spec.heldout.seeds.first + spec.heldout.seeds.count - 1} ({n} paired episodes).", "",
        "| | collision-free arrival | mean frames to target |", "|---|---|---|",
        row("winner", r.heldout_best), row("defaults", r.heldout_default), "",
        f"Discordant pairs: {r.only_best} only the winner, {r.only_default} only the defaults; "
        f"exact McNemar p = {r.p_value:.3g}.", "",
    ])  # fmt: skip
