"""A protocol's progress and outcomes as typed records: what ``GET /api/protocols/{id}``
answers, what ``/ws`` pushes (``op: protocol``) and what the store files with the protocol.

Each repeat of a trial is one *attempt* (a retry is another attempt of the same repeat), and
each attempt that started is one run of the store.  A characterisation protocol (``kind``
``speed`` or ``flow``) is one trial whose repeats are its steps: each step is an attempt with
no run (its fields are field tests), labelled with what it sets and what it measured, and its
points and fit are the record's ``result``.  Times are Unix epoch [s], durations [s], lengths
[px]."""

from __future__ import annotations

from enum import StrEnum
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from backend.experiments.spec import AnyProtocol, ProtocolSpec
from backend.experiments.sweep_result import SweepResult


class ProtocolState(StrEnum):
    """Where a protocol is: ``running`` a repeat, ``resting`` between repeats (coils at
    zero), ``paused`` by the operator (coils at zero), or ended: ``completed`` (every repeat
    ran, whatever their outcomes), ``stopped`` (a failure rule said stop) or ``aborted`` (the
    operator, the E-stop or a shutdown)."""

    RUNNING = "running"
    RESTING = "resting"
    PAUSED = "paused"
    COMPLETED = "completed"
    STOPPED = "stopped"
    ABORTED = "aborted"


ENDED = frozenset({ProtocolState.COMPLETED, ProtocolState.STOPPED, ProtocolState.ABORTED})


class Outcome(StrEnum):
    """How one attempt ended: ``success`` (every target reached), ``timeout`` (the time
    limit), ``collision`` (more contacts than allowed), ``lost`` (the robot lost), ``fail``
    (another fault, or it could not start), ``skipped`` (the operator skipped it), or
    ``aborted`` (the protocol was aborted during it)."""

    SUCCESS = "success"
    TIMEOUT = "timeout"
    COLLISION = "collision"
    LOST = "lost"
    FAIL = "fail"
    SKIPPED = "skipped"
    ABORTED = "aborted"


#: Outcomes that are the robot's failures, to which the trial's failure rule applies.
FAILURES = frozenset({Outcome.TIMEOUT, Outcome.COLLISION, Outcome.LOST, Outcome.FAIL})


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Attempt(_Model):
    """One attempt of a repeat: trial and repeat index (from 0), attempt number (0: the
    first try), its run (None: it never started), outcome and why, when it started and ended
    [epoch s], and what its frames measured (:class:`backend.experiments.watch.RunMeasures`):
    how long it ran [s] by the camera's clock (pauses excluded; simulated time on an
    accelerated sim), the contacts, the robot's path [px], the navigator's first plan per
    target summed [px] (None: it made none), and the straight line from the robot's start
    through the targets [px]."""

    trial: int
    repeat: int
    attempt: int = 0
    run_id: int | None = None
    outcome: Outcome
    reason: str
    started_at: float | None = None
    ended_at: float | None = None
    duration_s: float | None = None
    collisions: int = 0
    path_px: float | None = None
    plan_px: float | None = None
    straight_px: float | None = None


class Current(_Model):
    """The repeat under way: trial k and repeat r (from 0; a characterisation's step), its
    attempt, its run, how long it has run [s] (camera clock, pauses excluded), and a
    characterisation step's label (``40 Hz``)."""

    trial: int
    repeat: int
    attempt: int
    run_id: int | None
    elapsed_s: float
    collisions: int = 0
    label: str | None = None


class ProtocolProgress(_Model):
    """A protocol's progress: its id, kind, name, state (and why it ended), who started it,
    when [epoch s], the repeats (a characterisation's steps) in all and done, the one under
    way, the estimated time left [s] (None once ended), and every attempt so far, in order."""

    id: int
    kind: Literal["trials", "speed", "flow"] = "trials"
    name: str
    state: ProtocolState
    reason: str | None = None
    operator: str | None = None
    started_at: float
    ended_at: float | None = None
    n_trials: int
    n_repeats: int = Field(description="repeats over all trials (retries not counted)")
    done: int = Field(description="repeats finished (a retried repeat counts once)")
    current: Current | None = None
    eta_s: float | None = Field(default=None, description="estimated time left [s]")
    attempts: list[Attempt] = []


class ProtocolRecord(_Model):
    """A protocol as filed: its spec, its progress and (a characterisation) its result."""

    spec: AnyProtocol
    progress: ProtocolProgress
    result: SweepResult | None = Field(default=None, discriminator="kind")


def estimate_eta(spec: ProtocolSpec, progress: ProtocolProgress) -> float:
    """Seconds left [s]: each repeat still to run takes the mean duration of its trial's
    finished attempts (else of all attempts, else its time limit), plus its rest; the repeat
    under way what it has left of that."""
    durations = [a.duration_s for a in progress.attempts if a.duration_s is not None]
    overall = sum(durations) / len(durations) if durations else None

    def expected(k: int) -> float:
        own = [a.duration_s for a in progress.attempts if a.trial == k and a.duration_s]
        if own:
            return sum(own) / len(own)
        return overall if overall is not None else spec.trials[k].stop.time_limit_s

    cur = progress.current
    filed = {(a.trial, a.repeat) for a in progress.attempts}
    left = 0.0
    for k, trial in enumerate(spec.trials):
        for r in range(trial.repeats):
            if cur is not None and (cur.trial, cur.repeat) == (k, r):
                left += max(0.0, expected(k) - cur.elapsed_s)
            elif (k, r) not in filed:
                left += expected(k) + trial.rest_s
    return round(left, 1)
