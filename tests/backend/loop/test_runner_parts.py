"""The runner's parts on their own: the action queue and the loop-exception safety path."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from backend.loop.actions import ActionQueue
from backend.loop.status import ActionRejected
from backend.messages import Event, RunState
from tests.backend.support import Bench, wait_until


@pytest.fixture
def bench(tmp_path: Path) -> Iterator[Bench]:
    b = Bench(tmp_path)
    yield b
    b.close()


def test_action_queue_runs_in_order_and_reports_errors_to_the_caller() -> None:
    queue = ActionQueue(threading.Event())
    done: list[int] = []

    def record(n: int) -> int:
        done.append(n)
        return n

    first = queue.submit(lambda: record(1))
    failing = queue.submit(lambda: 1 / 0)
    cancelled = queue.submit(lambda: done.append(3))
    assert cancelled.cancel()
    last = queue.submit(lambda: record(4))
    queue.run_pending()
    assert done == [1, 4] and (first.result(0), last.result(0)) == (1, 4)
    assert isinstance(failing.exception(0), ZeroDivisionError)


def test_closed_action_queue_rejects_new_and_pending_actions() -> None:
    closed = threading.Event()
    queue = ActionQueue(closed)
    pending, cancelled = queue.submit(lambda: 1), queue.submit(lambda: 2)
    assert cancelled.cancel()
    closed.set()
    late = queue.submit(lambda: 3)
    assert isinstance(late.exception(0), ActionRejected)
    queue.reject_pending()  # a cancelled future is skipped, not an InvalidStateError
    assert isinstance(pending.exception(0), ActionRejected) and cancelled.cancelled()


def _loop_exceptions(bench: Bench) -> list[Event]:
    return [e for e in bench.store.events() if e.kind == "loop_exception"]


def test_a_loop_exception_during_a_run_is_one_event_tagged_with_the_run(bench: Bench) -> None:
    run_id = bench.start()
    wait_until(lambda: bench.coils.apply_count > 2, what="driving")
    bench.pipeline.raise_next = RuntimeError("boom")
    wait_until(lambda: bench.runner.status.run_id is None, what="run end")
    wait_until(lambda: bench.runner.status.state == RunState.IDLE, what="recovery")
    events = _loop_exceptions(bench)
    assert len(events) == 1 and events[0].run_id == run_id


def test_a_loop_exception_while_idle_is_still_an_event(bench: Bench) -> None:
    wait_until(lambda: bench.runner.status.seq >= 2, what="idle frames")
    bench.pipeline.raise_next = RuntimeError("idle boom")
    wait_until(lambda: len(_loop_exceptions(bench)) == 1, what="event")
    event = _loop_exceptions(bench)[0]
    assert event.run_id is None and "idle boom" in str(event.message)
    wait_until(lambda: bench.runner.status.state == RunState.IDLE, what="recovery")
    assert bench.coils.last_command.is_off
