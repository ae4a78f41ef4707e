"""Batch jobs on one executor, from this laptop to a Ray cluster (docs/scale-out.md).

* :mod:`~backend.batch.executor`: :class:`Executor` runs typed jobs in-process
  (``workers=1``, no Ray), on an embedded local Ray, or on a cluster (``address``);
* :mod:`~backend.batch.jobs`: one closed-loop episode as a job (:class:`EpisodeJob` →
  :class:`EpisodeOutcome`);
* :mod:`~backend.batch.spec`, :mod:`~backend.batch.sweep`, :mod:`~backend.batch.store`,
  :mod:`~backend.batch.report`: ``parkour sweep`` (spec, cells and resumption, Parquet,
  Markdown report);
* :mod:`~backend.batch.tune`: ``parkour tune`` (Ray Tune with OptunaSearch);
* :mod:`~backend.batch.bench`: what Ray costs per episode (``parkour sweep --bench``).

Only this package and the batch commands import Ray, and only when more than one worker is
asked for; the service never does (a contract in ``pyproject.toml``).
"""

from backend.batch.executor import Executor, ExecutorConfig, ExecutorError
from backend.batch.jobs import EpisodeJob, EpisodeOutcome, run_episode

__all__ = [
    "EpisodeJob",
    "EpisodeOutcome",
    "Executor",
    "ExecutorConfig",
    "ExecutorError",
    "run_episode",
]
