"""Multi-seed DQN training (``parkour train-escape --seeds K``, issue 19 item 4) as batch jobs:
one :class:`TrainJob` per recipe and seed, run by the
:class:`~backend.batch.executor.Executor`, and one report of the learning curves as mean ±
spread over seeds, beside the paper's Fig. 5B.

A job trains in its worker's own temporary directory with one process (``DummyVecEnv``, one
torch thread) and sends its checkpoints back as bytes, so on a cluster only the driver writes
files.  Training is seeded end to end, so a recipe and seed give the same curve and weights
in-process or on any worker.
"""

from __future__ import annotations

import csv
import io
import json
import statistics
import tempfile
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from backend.batch.executor import Executor
from models.curves import PAPER_FINAL_RETURN, PAPER_FINAL_SUCCESS
from models.presets import TrainPreset

#: The files of one training (see :mod:`models.train`) that make its checkpoint and record.
RUN_FILES = ("best.npz", "final.npz", "final_model.zip", "eval.csv", "summary.json")


#: Each env's (module, gymnasium id).
_ENVS = {
    "paper": ("models.escape_env", "VascularParkour/Escape-v0"),
    "nav": ("backend.scenarios.nav_escape_env", "VascularParkour/NavEscape-v0"),
}


@dataclass(frozen=True, slots=True)
class TrainEnv:
    """Where a policy trains: the paper's env (``VascularParkour/Escape-v0``) or the
    navigator-in-the-loop env (``VascularParkour/NavEscape-v0``) on ``families`` (None: all
    of them)."""

    kind: Literal["paper", "nav"] = "paper"
    families: tuple[str, ...] | None = None

    @property
    def registered_id(self) -> str:
        """The gymnasium id, as a training's record names it."""
        return _ENVS[self.kind][1]

    @property
    def env_id(self) -> str:
        """``module:id`` for :func:`models.train.train` (the module registers the id)."""
        return ":".join(_ENVS[self.kind])

    def env_kwargs(self) -> dict[str, Any]:
        if self.kind == "paper" or self.families is None:
            return {}
        from backend.scenarios.nav_escape_env import NavEscapeConfig

        return {"config": NavEscapeConfig(families=self.families)}

    def eval_kwargs(self) -> dict[str, Any]:
        """The in-training evaluation's env: in NavEscape-v0 the training env without the
        navigator's collision veto, so that the snapshot kept is the one whose own decisions
        escape best.  Behind the veto every escape succeeds (a 2·10⁴-step run evaluated 100 %
        from its first snapshot), and the untrained weights were kept."""
        if self.kind == "paper":
            return {}
        from backend.scenarios.nav_escape_env import NavEscapeConfig

        trained = self.env_kwargs().get("config", NavEscapeConfig())
        return {"config": replace(trained, safety_filter=False)}

    @property
    def suffix(self) -> str:
        """What a recipe's name carries of the env: nothing for the paper's."""
        return "" if self.kind == "paper" else "@nav"


@dataclass(frozen=True, slots=True)
class TrainJob:
    """Train ``preset`` with ``seed`` for ``steps`` env transitions (None: the preset's) in
    ``env``."""

    preset: TrainPreset
    seed: int
    steps: int | None = None
    env: TrainEnv = TrainEnv()

    @property
    def recipe(self) -> str:
        return self.preset.name + self.env.suffix

    @property
    def name(self) -> str:
        return f"{self.recipe}-seed{self.seed}"


@dataclass(frozen=True, slots=True)
class EvalPoint:
    """One in-training evaluation (Algorithm 5): greedy episodes on the fixed eval seeds."""

    steps: int
    success_rate: float
    mean_return: float
    mean_length: float


@dataclass(frozen=True, slots=True)
class TrainOutcome:
    """What one training produced: its curve, best evaluation, wall time [s] and its files."""

    recipe: str
    seed: int
    steps: int
    wall_time_s: float
    best_success: float
    best_return: float
    curve: tuple[EvalPoint, ...]
    files: Mapping[str, bytes]

    @property
    def final_success(self) -> float:
        return self.curve[-1].success_rate if self.curve else float("nan")


def run_training(job: TrainJob) -> TrainOutcome:
    """Train one recipe and seed (a module-level function, so a Ray worker imports it)."""
    from models.train import train

    with tempfile.TemporaryDirectory(prefix="parkour-train-") as tmp:
        out = Path(tmp)
        env_id, kwargs = job.env.env_id, job.env.env_kwargs()
        result = train(job.preset, out, seed=job.seed, steps=job.steps, vec="dummy",
                       progress=False, env_id=env_id, env_kwargs=kwargs,
                       eval_kwargs=job.env.eval_kwargs())  # fmt: skip
        files = {name: (out / name).read_bytes() for name in RUN_FILES if (out / name).exists()}
    return outcome_of(job.recipe, job.seed, files, result.wall_time_s)


def outcome_of(recipe: str, seed: int, files: Mapping[str, bytes], wall: float) -> TrainOutcome:
    """The outcome recorded by a training's ``eval.csv`` and ``summary.json``."""
    summary = json.loads(files["summary.json"])
    best = summary["best_eval"]
    return TrainOutcome(
        recipe=recipe,
        seed=seed,
        steps=int(summary["steps"]),
        wall_time_s=wall,
        best_success=float(best["success_rate"]),
        best_return=float(best["mean_return"]),
        curve=parse_curve(files["eval.csv"].decode()),
        files=dict(files),
    )


def parse_curve(text: str) -> tuple[EvalPoint, ...]:
    rows = csv.DictReader(io.StringIO(text))
    return tuple(
        EvalPoint(
            int(r["steps"]),
            float(r["success_rate"]),
            float(r["mean_return"]),
            float(r["mean_length"]),
        )
        for r in rows
    )


def train_seeds(
    ex: Executor,
    jobs: Sequence[TrainJob],
    out: Path,
    on_result: Callable[[TrainOutcome], None] | None = None,
) -> list[TrainOutcome]:
    """Run every job not already in ``out`` (a rerun resumes), write each one's files to
    ``out/RECIPE-seedK/`` as it arrives, then the report; return every outcome in job order."""
    out.mkdir(parents=True, exist_ok=True)
    done = {i: finished(out, job) for i, job in enumerate(jobs)}
    todo = [i for i, o in done.items() if o is None]

    def filed(index: int, outcome: TrainOutcome) -> None:
        _save(out / jobs[todo[index]].name, outcome)
        if on_result is not None:
            on_result(outcome)

    fresh = ex.map(run_training, [jobs[i] for i in todo], on_result=filed)
    outcomes = {
        **{i: o for i, o in done.items() if o is not None},
        **dict(zip(todo, fresh, strict=True)),
    }
    result = [outcomes[i] for i in range(len(jobs))]
    write_report(result, out)
    return result


def _save(folder: Path, outcome: TrainOutcome) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in outcome.files.items():
        (folder / name).write_bytes(data)


def finished(out: Path, job: TrainJob) -> TrainOutcome | None:
    """The outcome of ``job`` if a finished run of the same recipe and steps is in ``out``."""
    folder = out / job.name
    try:
        files = {n: (folder / n).read_bytes() for n in RUN_FILES if (folder / n).exists()}
        summary = json.loads(files["summary.json"])
    except (KeyError, OSError, ValueError):
        return None
    steps = job.steps if job.steps is not None else job.preset.total_steps
    if summary.get("steps") != steps or summary.get("preset") != job.preset.as_dict():
        return None
    env = {k: repr(v) for k, v in job.env.env_kwargs().items()}
    if summary.get("env") != job.env.registered_id or summary.get("env_config", {}) != env:
        return None  # trained elsewhere
    return outcome_of(job.recipe, job.seed, files, float(summary["wall_time_s"]))


@dataclass(frozen=True, slots=True)
class Spread:
    """Mean, sample standard deviation and range of one figure over seeds."""

    mean: float
    sd: float
    low: float
    high: float

    @classmethod
    def of(cls, values: Sequence[float]) -> Spread:
        sd = statistics.stdev(values) if len(values) > 1 else 0.0
        return cls(statistics.fmean(values), sd, min(values), max(values))

    def pct(self) -> str:
        mean, sd, low, high = (100 * v for v in (self.mean, self.sd, self.low, self.high))
        return f"{mean:.1f} ± {sd:.1f} % ({low:.1f}–{high:.1f})"


def by_recipe(outcomes: Sequence[TrainOutcome]) -> dict[str, list[TrainOutcome]]:
    groups: dict[str, list[TrainOutcome]] = defaultdict(list)
    for o in outcomes:
        groups[o.recipe].append(o)
    return dict(groups)


def markdown(outcomes: Sequence[TrainOutcome]) -> str:
    """The report: per seed, then per recipe as mean ± sd (range) over seeds."""
    lines = [
        "# Multi-seed DQN training",
        "",
        "Success is the in-training evaluation of Algorithm 5 (greedy, the fixed evaluation "
        "seeds); *best* is the snapshot kept, *final* the last evaluation. Fig. 5B of the "
        f"paper ends at a success rate of {PAPER_FINAL_SUCCESS[0]:.0%}–"
        f"{PAPER_FINAL_SUCCESS[1]:.0%} and a return of {PAPER_FINAL_RETURN[0]:.0f}–"
        f"{PAPER_FINAL_RETURN[1]:.0f}.",
        "",
        "| recipe | seeds | steps | best success | final success | best return | wall [s] |",
        "|---|---:|---:|---|---|---|---|",
    ]
    for recipe, runs in by_recipe(outcomes).items():
        best = Spread.of([o.best_success for o in runs])
        final = Spread.of([o.final_success for o in runs])
        ret = Spread.of([o.best_return for o in runs])
        wall = Spread.of([o.wall_time_s for o in runs])
        lines.append(
            f"| {recipe} | {len(runs)} | {runs[0].steps} | {best.pct()} | {final.pct()} | "
            f"{ret.mean:.2f} ± {ret.sd:.2f} | {wall.mean:.0f} ± {wall.sd:.0f} |"
        )
    lines += [
        "",
        "| run | best success | final success | best return | wall [s] |",
        "|---|---:|---:|---:|---:|",
    ]
    for o in outcomes:
        lines.append(
            f"| {o.recipe}-seed{o.seed} | {o.best_success:.1%} | {o.final_success:.1%} | "
            f"{o.best_return:.2f} | {o.wall_time_s:.0f} |"
        )
    return "\n".join(lines) + "\n\n![learning curves](curves.png)\n"


def write_report(outcomes: Sequence[TrainOutcome], out: Path) -> None:
    (out / "report.md").write_text(markdown(outcomes))
    plot(outcomes, out / "curves.png")


def mean_curve(
    runs: Sequence[TrainOutcome], field: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(steps, mean, sd) of ``field`` over the runs, on the evaluations they all have."""
    n = min(len(o.curve) for o in runs)
    steps = np.array([p.steps for p in runs[0].curve[:n]], dtype=np.float64)
    ys = np.array([[getattr(p, field) for p in o.curve[:n]] for o in runs], dtype=np.float64)
    sd = ys.std(axis=0, ddof=1) if len(runs) > 1 else np.zeros(n)
    return steps, ys.mean(axis=0), sd


def plot(outcomes: Sequence[TrainOutcome], png: Path) -> None:
    """Return (left) and success rate (right) against steps: mean ± sd per recipe, with the
    paper's final Fig. 5B range shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), constrained_layout=True)
    for ax, field, scale, paper in (
        (axes[0], "mean_return", 1.0, PAPER_FINAL_RETURN),
        (axes[1], "success_rate", 100.0, tuple(100 * v for v in PAPER_FINAL_SUCCESS)),
    ):
        ax.axhspan(*paper, color="0.85", label="paper Fig. 5B, end of training")
        for recipe, runs in by_recipe(outcomes).items():
            if not all(o.curve for o in runs):
                continue
            steps, mean, sd = mean_curve(runs, field)
            line = ax.plot(steps, scale * mean, lw=2, label=f"{recipe} (n = {len(runs)})")[0]
            ax.fill_between(
                steps, scale * (mean - sd), scale * (mean + sd), color=line.get_color(), alpha=0.25
            )
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    axes[0].set(xlabel="environment steps", ylabel="evaluation return")
    axes[1].set(xlabel="environment steps", ylabel="success rate [%]", ylim=(0, 100))
    fig.savefig(png, dpi=120)
    plt.close(fig)
