"""The protocol runner on a real Runner (the sim test world, oracle pipeline, 25 fps): the
failure rules (continue, retry, skip, stop), the E-stop aborting, pause, skip and abort, the
flow set per trial, and the coils at zero between repeats."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from backend.experiments.manager import ProtocolManager
from backend.experiments.progress import Outcome, ProtocolProgress, ProtocolState
from backend.experiments.runner import ProtocolRun
from backend.experiments.spec import ProtocolSpec
from backend.experiments.watch import Fanout, TrialWatch
from backend.loop.runner import Runner, RunnerConfig
from backend.messages import EventKind, RunState
from backend.recording.store import Store
from backend.settings import Settings
from hardware.sim.coils import SimCoils
from tests.backend.fakes import START, RecordingObserver, StraightLinePipeline, make_rig
from tests.backend.support import wait_until

FAR = (380.0, 280.0)  # too far for a 0.3 s time limit
NEAR = [(100.0, 60.0), START]  # out and back, about 1 s


class Rig:
    """A started Runner on the sim test world, with a protocol manager on it."""

    def __init__(self, tmp: Path) -> None:
        settings = Settings(data_dir=tmp, frontend_dir=tmp / "none")
        self.rig = make_rig(settings)
        self.store = Store(tmp / "db.sqlite3", batch_rows=10, flush_s=0.1)
        pipeline, coils = self.rig.build_pipeline(), self.rig.coils
        assert isinstance(pipeline, StraightLinePipeline) and isinstance(coils, SimCoils)
        self.pipeline, self.coils = pipeline, coils
        self.watch, self.seen = TrialWatch(), RecordingObserver()
        cfg = RunnerConfig(lost_robot_frames=3, rig={"t": 1})
        self.runner = Runner(self.rig.camera, self.coils, pipeline, self.store, cfg,
                             Fanout(self.seen, self.watch))  # fmt: skip
        self.runner.start()
        self.flows: list[float] = []
        self.published: list[ProtocolProgress] = []
        self.manager = ProtocolManager(
            self.runner, self.store, self.watch, lambda: self.rig.frame_size,
            flow=self, publish=self.published.append,
        )  # fmt: skip

    def set_flow(self, ul_min: float) -> None:
        self.flows.append(ul_min)

    def start(self, trials: list[dict[str, Any]]) -> ProtocolRun:
        first = {"robot": {"rule": "nearest", "at": START}}
        spec = ProtocolSpec.model_validate(
            {"name": "t", "trials": [first | trials[0], *trials[1:]]}
        )
        self.manager.start(spec, "tester")
        run = self.manager.active
        assert isinstance(run, ProtocolRun)
        return run

    def finish(self, run: ProtocolRun) -> ProtocolProgress:
        assert run.join(60), "the protocol did not end"
        return run.progress

    def close(self) -> None:
        self.manager.close()
        self.runner.close()
        self.rig.close()
        self.store.close()


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Rig]:
    r = Rig(tmp_path)
    yield r
    r.close()


def outcomes(p: ProtocolProgress) -> list[tuple[int, int, int, Outcome]]:
    return [(a.trial, a.repeat, a.attempt, a.outcome) for a in p.attempts]


def timeout(**rule: Any) -> dict[str, Any]:
    return {"targets": [FAR], "stop": {"time_limit_s": 0.3}, **rule}


def test_continue_files_each_failed_repeat_and_goes_on(rig: Rig) -> None:
    p = rig.finish(rig.start([timeout(repeats=2), {"targets": NEAR}]))
    assert p.state is ProtocolState.COMPLETED and p.done == 3
    assert outcomes(p) == [(0, 0, 0, Outcome.TIMEOUT), (0, 1, 0, Outcome.TIMEOUT),
                           (1, 0, 0, Outcome.SUCCESS)]  # fmt: skip
    failed = rig.store.get_run(p.attempts[0].run_id or -1)
    assert failed is not None and (failed["status"], failed["reason"]) == (
        "fail",
        f"protocol {p.id}: time limit 0.3 s",
    )
    assert 0.3 <= (p.attempts[0].duration_s or 0) < 5


def test_a_success_is_judged_by_its_end_however_late_the_runner_files_it(
    rig: Rig, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The runner lets go of a run just before it files the end; a worker preempted between
    the two (a loaded CI machine) must not turn an arrival into a failure."""
    real = rig.store.end_run

    def late(run_id: int, status: Any, reason: str) -> None:
        time.sleep(0.3)  # the worker, preempted between the two steps
        real(run_id, status, reason)

    monkeypatch.setattr(rig.store, "end_run", late)
    p = rig.finish(rig.start([{"targets": NEAR, "repeats": 2}]))
    assert p.state is ProtocolState.COMPLETED
    assert [a.outcome for a in p.attempts] == [Outcome.SUCCESS, Outcome.SUCCESS]
    records = [rig.store.get_run(a.run_id or -1) or {} for a in p.attempts]
    assert [r.get("status") for r in records] == ["success"] * 2


def test_retry_runs_the_repeat_again_up_to_its_retries(rig: Rig) -> None:
    p = rig.finish(rig.start([timeout(on_failure="retry", retries=2), {"targets": NEAR}]))
    assert outcomes(p) == [(0, 0, 0, Outcome.TIMEOUT), (0, 0, 1, Outcome.TIMEOUT),
                           (0, 0, 2, Outcome.TIMEOUT), (1, 0, 0, Outcome.SUCCESS)]  # fmt: skip
    assert p.done == 2 and len({a.run_id for a in p.attempts}) == 4  # one run per attempt


def test_skip_files_the_trials_remaining_repeats_as_skipped(rig: Rig) -> None:
    p = rig.finish(rig.start([timeout(on_failure="skip", repeats=3), {"targets": NEAR}]))
    assert outcomes(p) == [(0, 0, 0, Outcome.TIMEOUT), (0, 1, 0, Outcome.SKIPPED),
                           (0, 2, 0, Outcome.SKIPPED), (1, 0, 0, Outcome.SUCCESS)]  # fmt: skip
    assert [a.run_id is None for a in p.attempts] == [False, True, True, False]
    assert p.state is ProtocolState.COMPLETED and p.done == 4


def test_stop_ends_the_protocol_at_the_first_failure(rig: Rig) -> None:
    p = rig.finish(rig.start([timeout(on_failure="stop", repeats=3), {"targets": NEAR}]))
    assert outcomes(p) == [(0, 0, 0, Outcome.TIMEOUT)]
    assert p.state is ProtocolState.STOPPED and "rule: stop" in (p.reason or "")
    assert len(rig.store.protocol_runs(p.id)) == 1


def test_a_lost_robot_fails_the_repeat_through_the_runners_own_path(rig: Rig) -> None:
    run = rig.start([{"targets": [FAR], "on_failure": "stop"}])
    wait_until(lambda: run.progress.current and run.progress.current.run_id, what="a run")
    rig.pipeline.hide_robot = True
    p = rig.finish(run)
    assert outcomes(p) == [(0, 0, 0, Outcome.LOST)] and p.state is ProtocolState.STOPPED
    assert p.attempts[0].reason == "robot lost for 4 frames"
    assert rig.coils.last_command.is_off


def test_the_estop_aborts_the_protocol_and_marks_its_run(rig: Rig) -> None:
    run = rig.start([{"targets": [FAR], "repeats": 3}])
    wait_until(lambda: rig.coils.apply_count > 3, what="the coils driving")
    rig.runner.estop("tester")
    p = rig.finish(run)
    assert p.state is ProtocolState.ABORTED and p.reason == "E-stop"
    assert outcomes(p) == [(0, 0, 0, Outcome.ABORTED)]
    record = rig.store.get_run(p.attempts[0].run_id or -1)
    assert record is not None and (record["status"], record["reason"]) == ("abort", "E-stop")
    assert len(rig.store.protocol_runs(p.id)) == 1  # no other repeat started
    assert rig.coils.last_command.is_off and rig.runner.status.estop
    assert EventKind.PROTOCOL_ENDED in rig.seen.kinds()


def test_pause_zeroes_the_coils_and_resume_skip_and_abort_steer_the_runs(rig: Rig) -> None:
    run = rig.start([{"targets": [FAR], "repeats": 3, "stop": {"time_limit_s": 600}}])
    wait_until(lambda: rig.runner.status.state == RunState.RUNNING, what="the first run")
    run.pause()
    wait_until(lambda: run.progress.state is ProtocolState.PAUSED, what="paused")
    assert rig.runner.status.state == RunState.PAUSED and rig.coils.last_command.is_off
    frozen = run.progress.current and run.progress.current.elapsed_s
    run.resume()
    wait_until(lambda: rig.runner.status.state == RunState.RUNNING, what="resumed")
    first = rig.runner.status.run_id
    run.skip("tester")
    wait_until(lambda: rig.runner.status.run_id not in (None, first), what="the next repeat")
    run.abort("by tester")
    p = rig.finish(run)
    assert outcomes(p) == [(0, 0, 0, Outcome.SKIPPED), (0, 1, 0, Outcome.ABORTED)]
    assert (p.state, p.reason) == (ProtocolState.ABORTED, f"protocol {p.id} aborted: by tester")
    assert (p.attempts[0].duration_s or 0) >= (frozen or 0)
    runs = rig.store.protocol_runs(p.id)
    assert [(r["status"], r["reason"]) for r in runs] == [
        ("abort", f"protocol {p.id}: skipped by tester"),
        ("abort", f"protocol {p.id} aborted: by tester"),
    ]
    assert rig.coils.last_command.is_off and rig.runner.status.run_id is None
    assert {s.state for s in rig.published} >= {ProtocolState.PAUSED, ProtocolState.ABORTED}


def test_the_flow_is_set_per_trial_and_stopped_at_the_end(rig: Rig) -> None:
    p = rig.finish(rig.start([{"targets": NEAR, "flow_ul_min": 2.5},
                              {"targets": NEAR, "flow_ul_min": -1.0}]))  # fmt: skip
    assert p.state is ProtocolState.COMPLETED and rig.flows == [2.5, -1.0, 0.0]
    assert "flow 2.5 µL/min" in (rig.store.protocol_runs(p.id)[0]["note"] or "")


def test_a_pump_that_refuses_the_flow_stops_the_protocol(rig: Rig) -> None:
    def dead_pump(ul_min: float) -> None:
        raise TimeoutError("the pump did not answer")

    rig.set_flow = dead_pump  # type: ignore[method-assign]
    p = rig.finish(rig.start([{"targets": NEAR}, {"targets": NEAR, "flow_ul_min": 3.0}]))
    assert outcomes(p) == [(0, 0, 0, Outcome.SUCCESS), (1, 0, 0, Outcome.FAIL)]
    why = "flow 3 µL/min not set: TimeoutError: the pump did not answer"
    assert (p.state, p.reason, p.attempts[1].reason) == (ProtocolState.STOPPED, why, why)
    assert len(rig.store.protocol_runs(p.id)) == 1  # no run at the wrong flow


def test_the_coils_are_at_zero_between_repeats(rig: Rig) -> None:
    run = rig.start([{"targets": NEAR, "repeats": 2, "rest_s": 0.5}])
    wait_until(lambda: run.progress.state is ProtocolState.RESTING, what="the rest")
    assert rig.runner.status.run_id is None and not rig.runner.status.coils_active
    assert rig.coils.last_command.is_off
    p = rig.finish(run)
    assert [a.outcome for a in p.attempts] == [Outcome.SUCCESS] * 2


def test_a_second_protocol_or_an_active_run_is_refused(rig: Rig) -> None:
    from backend.experiments.manager import ProtocolRefused

    run = rig.start([{"targets": [FAR], "stop": {"time_limit_s": 600}}])
    spec = ProtocolSpec.model_validate({"name": "b", "trials": [{"targets": NEAR}]})
    with pytest.raises(ProtocolRefused, match=f"protocol {run.id} is running"):
        rig.manager.start(spec, "tester")
    run.abort("by tester")
    rig.finish(run)
    rig.runner.select_robot(*START).result(5)
    rig.runner.set_targets([FAR]).result(5)
    rig.runner.start_run("by hand").result(5)
    with pytest.raises(ProtocolRefused, match="is active"):
        rig.manager.start(spec, "tester")
