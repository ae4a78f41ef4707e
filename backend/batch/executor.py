"""The one executor of every batch job: a list of typed jobs in, their results out, in order.

Three ways to run, chosen by :class:`ExecutorConfig`:

* ``in-process`` (``workers=1``): a plain loop in this process; Ray is never imported, so it
  is the one to debug with;
* ``local`` (``workers=N`` > 1, or None for every CPU): an embedded Ray started on this
  machine for the duration of the ``with`` block, bound to 127.0.0.1, no dashboard;
* ``cluster`` (``address``, or the ``RAY_ADDRESS`` environment variable): joins a running Ray
  cluster (``ray start --head`` or ``ray up``); every node must have this project installed.

Each job is one Ray task (``num_cpus=1``); at most ``max_in_flight`` are submitted at once
(default: twice the cluster's CPUs), so a study of a million episodes never holds a million
object references.  Results come back in the order of the jobs, whatever order the workers
finish in, and ``on_result`` sees each one as it arrives (progress bars, incremental files).
The job function must be a module-level function, so that a worker imports it by name.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Literal, TypeVar

J = TypeVar("J")
R = TypeVar("R")

ExecutorMode = Literal["in-process", "local", "cluster"]
OnResult = Callable[[int, Any], None]


class ExecutorError(ValueError):
    """The executor's settings contradict each other (e.g. ``workers=1`` with an address)."""


@dataclass(frozen=True, slots=True)
class ExecutorConfig:
    """``workers`` 1 = in-process, N > 1 = a local Ray with N CPUs, None = every local CPU
    (or the cluster's, with an address); ``address`` a Ray cluster to join ("auto",
    "HOST:PORT" or "ray://HOST:10001"; None reads ``RAY_ADDRESS``); ``temp_dir`` the local
    Ray's session directory (None: Ray's default); ``max_in_flight`` tasks submitted at once;
    ``force_ray`` runs even one worker on a local Ray (to measure Ray's own cost)."""

    workers: int | None = 1
    address: str | None = None
    temp_dir: str | None = None
    max_in_flight: int | None = None
    force_ray: bool = False

    @property
    def mode(self) -> ExecutorMode:
        address = self.address or os.environ.get("RAY_ADDRESS")
        if self.workers is not None and self.workers < 1:
            raise ExecutorError(f"workers must be at least 1, got {self.workers}")
        if self.workers == 1 and not self.force_ray:
            if self.address:
                raise ExecutorError("--workers 1 runs in-process; it cannot join --address")
            return "in-process"
        return "cluster" if address else "local"


class Executor(AbstractContextManager["Executor"]):
    """Runs jobs with the mode of its :class:`ExecutorConfig`; use it as a context manager
    (the local Ray lives as long as the ``with`` block; a joined cluster is left running)."""

    def __init__(self, config: ExecutorConfig | None = None) -> None:
        self.config = config or ExecutorConfig()
        self.mode: ExecutorMode = self.config.mode
        self._ray: Any = None
        self._remotes: dict[Callable[..., Any], Any] = {}

    def __enter__(self) -> Executor:
        if self.mode != "in-process":
            self._ray = _start_ray(self.config, self.mode)
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._ray is not None:
            self._ray.shutdown()  # a joined cluster keeps running; only our connection ends
            self._ray = None
        self._remotes.clear()

    @property
    def cpus(self) -> int:
        """CPUs the jobs share (1 in-process)."""
        if self._ray is None:
            return 1
        return max(1, int(self._ray.cluster_resources().get("CPU", 1)))

    def map(
        self, fn: Callable[[J], R], jobs: Sequence[J], on_result: OnResult | None = None
    ) -> list[R]:
        """``[fn(job) for job in jobs]``, run by the executor's mode; a job's exception is
        raised here (the first to fail, in completion order)."""
        results: list[Any] = [None] * len(jobs)
        for index, result in self.imap_unordered(fn, jobs):
            results[index] = result
            if on_result is not None:
                on_result(index, result)
        return results

    def imap_unordered(self, fn: Callable[[J], R], jobs: Sequence[J]) -> Iterator[tuple[int, R]]:
        """(index, result) pairs as the jobs finish."""
        if self._ray is None:
            if self.mode != "in-process":
                raise RuntimeError("enter the executor (with Executor(...) as ex) first")
            for index, job in enumerate(jobs):
                yield index, fn(job)
            return
        yield from self._ray_imap(fn, jobs)

    def _ray_imap(self, fn: Callable[[J], R], jobs: Sequence[J]) -> Iterator[tuple[int, R]]:
        ray = self._ray
        remote = self._remotes.get(fn)
        if remote is None:
            remote = self._remotes[fn] = ray.remote(num_cpus=1)(fn)
        window = self.config.max_in_flight or 2 * self.cpus
        pending: dict[Any, int] = {}
        next_job = 0
        while next_job < len(jobs) or pending:
            while next_job < len(jobs) and len(pending) < window:
                pending[remote.remote(jobs[next_job])] = next_job
                next_job += 1
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                yield pending.pop(ref), _get(ray, ref)


def _get(ray: Any, ref: Any) -> Any:
    """The task's value; a task's own exception is re-raised as itself, not as a Ray error."""
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as exc:
        cause = exc.cause
        if isinstance(cause, Exception):
            raise cause from exc
        raise


def _start_ray(config: ExecutorConfig, mode: ExecutorMode) -> Any:
    import ray

    if mode == "cluster":
        # Remote nodes do not inherit this shell: keep BLAS single-threaded there too.
        env = {"OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "1")}
        ray.init(
            address=config.address or os.environ.get("RAY_ADDRESS"),
            runtime_env={"env_vars": env},
            log_to_driver=False,
            configure_logging=False,
        )
        return ray
    ray.init(
        address="local",  # never join a cluster named by RAY_ADDRESS here
        num_cpus=config.workers or os.cpu_count() or 1,
        num_gpus=0,
        include_dashboard=False,
        _node_ip_address="127.0.0.1",
        _temp_dir=config.temp_dir,
        log_to_driver=False,
        configure_logging=False,
        # Ray runs its workers at niceness 15 to keep its own control plane responsive; here
        # the workers are the job, and at 15 any other load starves them (a 10 s training
        # task did not finish in 184 s beside two CPU hogs)
        _system_config={"worker_niceness": 0},
    )
    return ray
