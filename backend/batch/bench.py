"""What Ray costs: Fig. 6A episodes per second in-process and on a local Ray at 1 … N
workers, and Ray's overhead per task (``parkour sweep --bench``).

Per-task overhead is measured two ways: the round trip of an empty task (submit, schedule,
run, return) over many tasks, and, for real episodes on one Ray worker, the wall time per
episode minus the time the episode itself took inside the worker.  Ray's start-up is reported
apart, since a sweep pays it once.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from backend.batch.executor import Executor, ExecutorConfig
from backend.batch.jobs import EpisodeJob, EpisodeOutcome, run_episode

SCENARIO = "dense-fixed-target"  # Fig. 6A


def noop(x: int) -> int:
    """An empty task: what the executor costs when the job costs nothing."""
    return x


@dataclass(frozen=True, slots=True)
class Throughput:
    """One measured way to run: label, workers, episodes, wall time [s] of the episodes,
    Ray's start-up [s] (0 in-process), overhead per task [ms] (empty-task round trip, and
    episode wall minus in-worker time on one worker)."""

    label: str
    workers: int
    episodes: int
    wall_s: float
    startup_s: float = 0.0
    noop_ms: float | None = None
    overhead_ms: float | None = None

    @property
    def episodes_per_s(self) -> float:
        return self.episodes / self.wall_s

    def line(self) -> str:
        extra = f"  start-up {self.startup_s:5.1f} s" if self.startup_s else ""
        if self.noop_ms is not None:
            extra += f"  empty task {self.noop_ms:6.2f} ms"
        if self.overhead_ms is not None:
            extra += f"  overhead/episode {self.overhead_ms:6.1f} ms"
        return (
            f"{self.label:12s} workers {self.workers}  {self.episodes:4d} episodes"
            f"  {self.wall_s:7.1f} s  {self.episodes_per_s:6.3f} episodes/s{extra}"
        )


def bench_jobs(seeds: int, first_seed: int = 0) -> list[EpisodeJob]:
    """Fig. 6A with the rule controller and no CPU budget (outcomes independent of load)."""
    return [
        EpisodeJob(SCENARIO, s, "rule", nav_params={"frame_budget_ms": None})
        for s in range(first_seed, first_seed + seeds)
    ]


def measure(
    seeds: int,
    workers: Sequence[int] = (1, 2),
    noop_tasks: int = 200,
    temp_dir: str | None = None,
    say: Callable[[str], None] = print,
) -> list[Throughput]:
    """In-process, then a local Ray at each of ``workers``; the same seeds each time.  The
    first episode is run once beforehand so that imports are not timed."""
    jobs = bench_jobs(seeds)
    run_episode(bench_jobs(1, first_seed=10_000)[0])  # warm the imports
    results = []
    t0 = time.perf_counter()
    inproc = [run_episode(j) for j in jobs]
    results.append(Throughput("in-process", 1, seeds, time.perf_counter() - t0))
    say(results[-1].line())
    for n in workers:
        results.append(_ray(jobs, n, noop_tasks, temp_dir, inproc))
        say(results[-1].line())
    return results


def _ray(
    jobs: list[EpisodeJob],
    n: int,
    noop_tasks: int,
    temp_dir: str | None,
    reference: list[EpisodeOutcome],
) -> Throughput:
    t0 = time.perf_counter()
    with Executor(ExecutorConfig(workers=n, temp_dir=temp_dir, force_ray=True)) as ex:
        ex.map(noop, list(range(2 * n)))  # start the worker processes
        startup = time.perf_counter() - t0
        t1 = time.perf_counter()
        ex.map(noop, list(range(noop_tasks)))
        noop_ms = (time.perf_counter() - t1) / noop_tasks * 1e3
        ex.map(run_episode, jobs[:n])  # every worker imports the stack once
        t2 = time.perf_counter()
        outcomes = ex.map(run_episode, jobs)
        wall = time.perf_counter() - t2
    if [o.outcome() for o in outcomes] != [o.outcome() for o in reference]:
        raise AssertionError("Ray and in-process outcomes differ")
    inside = sum(o.episode_s for o in outcomes)
    overhead = (wall - inside) / len(jobs) * 1e3 if n == 1 else None
    return Throughput("ray local", n, len(jobs), wall, startup, noop_ms, overhead)
