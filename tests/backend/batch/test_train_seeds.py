"""Multi-seed DQN training on the executor (issue 19 item 4): one trial per recipe and seed,
each with its own checkpoint, one report of the curves as mean ± spread; reruns resume."""

import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from backend.batch.executor import Executor, ExecutorConfig
from backend.batch.train_seeds import (
    Spread,
    TrainJob,
    TrainOutcome,
    finished,
    markdown,
    train_seeds,
)
from models.policy import load_policy

from .support import tiny_recipe


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[TrainOutcome]]:
    out = tmp_path_factory.mktemp("multi")
    jobs = [TrainJob(tiny_recipe(), seed) for seed in (0, 1)]
    with Executor(ExecutorConfig(workers=1)) as ex:
        return out, train_seeds(ex, jobs, out)


def test_every_seed_gets_its_own_checkpoint_and_curve(
    trained: tuple[Path, list[TrainOutcome]],
) -> None:
    out, outcomes = trained
    assert [(o.recipe, o.seed, o.steps) for o in outcomes] == [("tiny", 0, 600), ("tiny", 1, 600)]
    for o in outcomes:
        assert [p.steps for p in o.curve] == [200, 400, 600]  # every eval_every transitions
        policy = load_policy(out / f"tiny-seed{o.seed}" / "best.npz")
        assert policy.act(np.zeros(16, dtype=np.float32)) in range(9)
        assert (out / f"tiny-seed{o.seed}" / "final_model.zip").stat().st_size > 0
    a, b = (np.load(out / f"tiny-seed{s}" / "final.npz") for s in (0, 1))
    assert not np.array_equal(a["W0"], b["W0"])  # the seeds really differ


def test_the_report_gives_mean_and_spread_over_seeds(
    trained: tuple[Path, list[TrainOutcome]],
) -> None:
    out, outcomes = trained
    text = (out / "report.md").read_text()
    best = Spread.of([o.best_success for o in outcomes])
    assert f"| tiny | 2 | 600 | {best.pct()} |" in text
    assert "tiny-seed0" in text and "tiny-seed1" in text
    assert (out / "curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert markdown(outcomes) == text


def test_a_rerun_trains_only_what_is_missing(
    trained: tuple[Path, list[TrainOutcome]], tmp_path: Path
) -> None:
    done, outcomes = trained
    out = tmp_path / "multi"
    shutil.copytree(done, out)
    arrived: list[TrainOutcome] = []
    jobs = [TrainJob(tiny_recipe(), seed) for seed in (0, 1)]
    with Executor(ExecutorConfig(workers=1)) as ex:
        again = train_seeds(ex, jobs, out, on_result=arrived.append)
    assert arrived == []
    assert [o.curve for o in again] == [o.curve for o in outcomes]
    # a run of other steps or another recipe is not the job's: it would be trained again
    assert finished(out, TrainJob(tiny_recipe(), 0, steps=800)) is None
    assert finished(out, TrainJob(replace(tiny_recipe(), batch_size=64), 0)) is None
    (out / "tiny-seed1" / "summary.json").write_text("{")  # a torn summary
    assert finished(out, jobs[1]) is None
    assert finished(out, jobs[0]) is not None


def test_spread_of_known_values() -> None:
    s = Spread.of([0.7, 0.8, 0.9])
    assert (s.mean, s.low, s.high) == pytest.approx((0.8, 0.7, 0.9))
    assert s.sd == pytest.approx(0.1)
    assert s.pct() == "80.0 ± 10.0 % (70.0–90.0)"
