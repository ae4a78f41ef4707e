"""The executor on an embedded local Ray (2 CPUs, 127.0.0.1, a temporary session directory)
against the in-process loop: the same cells give the same rows."""

import io
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from backend.batch.escape_eval import chunks, evaluate_on
from backend.batch.executor import Executor, ExecutorConfig, ExecutorError
from backend.batch.jobs import EpisodeJob, run_episode
from backend.batch.store import read_table
from backend.batch.sweep import run_sweep
from backend.batch.train_seeds import TrainJob, run_training
from models.evaluate import play

from .support import outcome_rows, tiny, tiny_recipe


def square(x: int) -> int:
    return x * x


def niceness(_: int) -> int:
    return os.nice(0)


@pytest.fixture(scope="module")
def local_ray() -> Iterator[Executor]:
    temp = tempfile.mkdtemp(prefix="rayt", dir="/tmp")  # short: Ray's socket paths are bounded
    ex = Executor(ExecutorConfig(workers=2, temp_dir=temp))
    try:
        with ex:
            yield ex
    finally:
        shutil.rmtree(temp, ignore_errors=True)


def test_modes_follow_workers_and_address(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    assert ExecutorConfig(workers=1).mode == "in-process"
    assert ExecutorConfig(workers=3).mode == "local"
    assert ExecutorConfig(workers=None, address="10.0.0.1:6379").mode == "cluster"
    monkeypatch.setenv("RAY_ADDRESS", "10.0.0.1:6379")
    assert ExecutorConfig(workers=None).mode == "cluster"
    assert ExecutorConfig(workers=1).mode == "in-process"  # --workers 1 always means no Ray
    with pytest.raises(ExecutorError, match="in-process"):
        _ = ExecutorConfig(workers=1, address="10.0.0.1:6379").mode
    with pytest.raises(ExecutorError):
        _ = ExecutorConfig(workers=0).mode


def test_in_process_never_imports_ray() -> None:
    code = (
        "import sys\n"
        "from backend.batch import Executor, ExecutorConfig, EpisodeJob, run_episode\n"
        "with Executor(ExecutorConfig(workers=1)) as ex:\n"
        "    [r] = ex.map(run_episode, [EpisodeJob('single-obstacle', 0, max_frames=3)])\n"
        "assert r.frames == 3, r\n"
        "assert 'ray' not in sys.modules, 'ray was imported'\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_ray_returns_results_in_job_order(local_ray: Executor) -> None:
    assert local_ray.mode == "local" and local_ray.cpus == 2
    seen = []
    out = local_ray.map(square, list(range(25)), on_result=lambda i, r: seen.append(i))
    assert out == [x * x for x in range(25)]
    assert sorted(seen) == list(range(25))


def test_a_failing_job_raises_its_own_exception(local_ray: Executor) -> None:
    with pytest.raises(KeyError, match="unknown scenario"):
        local_ray.map(run_episode, [EpisodeJob("nowhere", 0)])


def test_a_two_worker_ray_sweep_equals_the_in_process_one_seed_for_seed(
    local_ray: Executor, inproc_tiny: pa.Table, tmp_path: Path
) -> None:
    run_sweep(tiny(2), tmp_path, local_ray, progress=False, flush_every=3)
    a, b = inproc_tiny, read_table(tmp_path)
    assert a.num_rows == b.num_rows == 8
    assert outcome_rows(a) == outcome_rows(b)
    assert len({r["path_length"] for r in outcome_rows(a)}) > 1  # the seeds really differ


@pytest.mark.parametrize("policy", ["rule", "random"])
def test_escape_evaluation_on_two_ray_workers_equals_the_in_process_one(
    local_ray: Executor, policy: str
) -> None:
    jobs = chunks(policy, 3, 0, 45, local_ray.cpus)
    assert [(j.first, j.count) for j in jobs] == [(0, 20), (20, 20), (40, 5)]  # really split
    on_ray = evaluate_on(local_ray, policy, 45, seed=3)
    here = play(policy, episodes=45, seed=3)
    for name in ("success", "collided", "truncated", "returns", "lengths"):
        assert getattr(on_ray, name).tolist() == getattr(here, name).tolist(), name


def test_a_training_on_a_ray_worker_equals_the_in_process_one(local_ray: Executor) -> None:
    jobs = [TrainJob(tiny_recipe(), 4)]
    (on_ray,) = local_ray.map(run_training, jobs)
    here = run_training(jobs[0])
    assert on_ray.curve == here.curve and len(here.curve) == 3
    a, b = (np.load(io.BytesIO(o.files["final.npz"])) for o in (on_ray, here))
    assert sorted(a.files) == sorted(b.files)
    for name in a.files:
        assert np.array_equal(a[name], b[name]), name


def test_ray_workers_run_at_the_drivers_priority(local_ray: Executor) -> None:
    """Not Ray's default niceness 15, at which any other load on the machine starves them."""
    assert local_ray.map(niceness, [0, 1]) == [os.nice(0)] * 2
