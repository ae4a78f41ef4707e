"""The runner as an explicit state machine (cf. pymmcore-plus ``MDARunner``): every state
change is checked against one transition table, and ``step_once()`` drives it one cycle at a
time on the test's own thread, with no live worker thread to poll."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from backend.loop.status import (
    TRANSITIONS,
    ActionRejected,
    IllegalTransition,
    check_transition,
)
from backend.messages import RunState
from tests.backend.fakes import RecordingObserver
from tests.backend.support import Stepped


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Stepped]:
    s = Stepped(tmp_path, observer=RecordingObserver())
    yield s
    s.close()


def current_state(rig: Stepped) -> RunState:
    """The runner's state now (a call, so mypy does not keep an earlier comparison's narrowing)."""
    return rig.runner.status.state


def test_the_table_names_every_state_and_its_diagram_shows_them() -> None:
    assert set(TRANSITIONS) == set(RunState)
    for state in RunState:
        assert state.value in (RunState.__doc__ or "")
        check_transition(state, state)  # staying put is always allowed
        check_transition(state, RunState.ERROR if state != RunState.ERROR else RunState.IDLE)
    with pytest.raises(IllegalTransition, match="idle cannot become paused"):
        check_transition(RunState.IDLE, RunState.PAUSED)
    with pytest.raises(IllegalTransition):
        check_transition(RunState.ERROR, RunState.RUNNING)


def test_state_changes_only_through_the_checked_method(rig: Stepped) -> None:
    with pytest.raises(TypeError, match="_set_state"):
        rig.runner._update(state=RunState.RUNNING)
    with pytest.raises(IllegalTransition):
        rig.runner._set_state(RunState.STOPPING)  # idle → stopping is not in the table


def test_step_once_drives_a_whole_run_without_a_worker_thread(rig: Stepped) -> None:
    assert not rig.runner.alive
    run_id = rig.start()
    assert current_state(rig) == RunState.RUNNING
    for _ in range(2000):
        rig.runner.step_once()
        if current_state(rig) == RunState.IDLE:
            break
    assert current_state(rig) == RunState.IDLE and not rig.runner.alive
    assert rig.store.sync(10)
    run = rig.store.get_run(run_id)
    assert run is not None and (run["status"], run["reason"]) == ("success", "all targets reached")
    assert run["n_frames"] == len(rig.store.telemetry(run_id)) > 5


def test_pause_resume_stop_follow_the_table_and_every_state_seen_is_legal(rig: Stepped) -> None:
    observer = rig.runner.observer
    assert isinstance(observer, RecordingObserver)
    rig.start([(390.0, 290.0)])
    rig.steps(3)
    rig.act(rig.runner.pause())
    assert rig.runner.status.state == RunState.PAUSED and rig.coils.last_command.is_off
    with pytest.raises(ActionRejected, match="cannot pause while paused"):
        rig.act(rig.runner.pause())
    rig.act(rig.runner.resume())
    rig.steps(2)
    assert rig.coils.last_command.is_off is False
    rig.act(rig.runner.stop_run())
    seen = [s.state for s in observer.states]
    assert [a for a, b in zip(seen, seen[1:], strict=False) if a != b] == [
        RunState.IDLE, RunState.RUNNING, RunState.PAUSED, RunState.RUNNING, RunState.STOPPING,
    ]  # fmt: skip
    assert seen[-1] == RunState.IDLE
    for a, b in zip(seen, seen[1:], strict=False):
        check_transition(a, b)


def test_a_loop_exception_enters_error_then_idle_on_the_next_cycle(rig: Stepped) -> None:
    observer = rig.runner.observer
    assert isinstance(observer, RecordingObserver)
    run_id = rig.start()
    rig.pipeline.raise_next = RuntimeError("boom")
    rig.runner.step_once()
    assert current_state(rig) == RunState.ERROR and rig.runner.status.run_id is None
    assert rig.coils.last_command.is_off
    rig.runner.step_once()
    assert current_state(rig) == RunState.IDLE
    assert observer.kinds().count("loop_exception") == 1 and "recovered" in observer.kinds()
    assert rig.store.sync(10)
    run = rig.store.get_run(run_id)
    assert run is not None and run["status"] == "fail" and "boom" in run["reason"]


def test_step_once_is_refused_while_the_worker_thread_runs(rig: Stepped) -> None:
    rig.runner.start()
    with pytest.raises(RuntimeError, match="worker thread"):
        rig.runner.step_once()
