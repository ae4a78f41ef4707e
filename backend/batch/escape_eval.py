"""Escape-policy evaluation (``parkour eval-escape``) as batch jobs: a policy's seeded episodes
of the training env (:class:`models.escape_env.EscapeEnv`) cut into consecutive chunks, one
job each, run by the :class:`~backend.batch.executor.Executor` and joined in order.

Episode i is the same game whichever chunk plays it (:func:`models.evaluate.play`), so the
outcomes are identical, episode for episode, in-process or on any number of Ray workers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from backend.batch.executor import Executor
from models.evaluate import Outcomes, concat, play

#: Fewest episodes in one job: a Ray task costs ≈ 25 ms, an episode a few ms to a second.
MIN_CHUNK = 20


@dataclass(frozen=True, slots=True)
class EscapeEvalJob:
    """Episodes ``first`` … ``first + count − 1`` of an evaluation of ``policy`` with ``seed``."""

    policy: str
    seed: int
    first: int
    count: int


def run_escape_eval(job: EscapeEvalJob) -> Outcomes:
    """Play one chunk (a module-level function, so a Ray worker imports it by name)."""
    return play(job.policy, episodes=job.count, seed=job.seed, first=job.first)


def chunks(policy: str, seed: int, first: int, episodes: int, workers: int) -> list[EscapeEvalJob]:
    """Episodes ``first`` … ``first + episodes − 1`` in consecutive jobs: about four per
    worker (the slowest chunk bounds the wall time), none under :data:`MIN_CHUNK`."""
    size = max(MIN_CHUNK, math.ceil(episodes / (4 * max(1, workers))))
    return [
        EscapeEvalJob(policy, seed, start, min(size, first + episodes - start))
        for start in range(first, first + episodes, size)
    ]


def evaluate_on(ex: Executor, policy: str, episodes: int, seed: int, first: int = 0) -> Outcomes:
    """Episodes ``first`` … ``first + episodes − 1`` of ``policy``, played by ``ex``."""
    if episodes <= 0:
        raise ValueError("no episodes to play")
    if ex.mode == "in-process":
        return play(policy, episodes=episodes, seed=seed, first=first)
    parts = ex.map(run_escape_eval, chunks(policy, seed, first, episodes, ex.cpus))
    return concat(parts)
