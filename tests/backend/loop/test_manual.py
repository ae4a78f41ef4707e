"""Manual drive (issue #17): the deadman, the coil guard, the limits and the manual run's
record, on a runner driven one cycle at a time (``Stepped``: no camera frame arrives unless
the test steps).

The watchdog's zero is bounded here by :data:`LATE_S`, a freeze detector that a busy CI machine
cannot fail; its own bound (``DEADMAN_S``, 150 ms) is a figure of ``parkour bench safety``."""

from __future__ import annotations

import math
import sqlite3
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from backend.loop.contract import LoopParams
from backend.loop.safety import MANUAL_TTL_S, Deadman
from backend.loop.status import (
    MAX_AMPLITUDE_MT,
    MAX_FREQUENCY_HZ,
    ActionRejected,
    ManualCommand,
    RunKind,
)
from backend.messages import RunState
from backend.recording.store import Store
from backend.telemetry import CoilTelemetry
from tests.backend.fakes import START
from tests.backend.support import Stepped

LATE_S = 1.0  # zeroed later than this: the watchdog is stuck, not only the machine busy

RIGHT, DOWN = 0.0, math.pi / 2


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Stepped]:
    s = Stepped(tmp_path)
    yield s
    s.close()


def manual_run(s: Stepped, ttl_s: float = 60.0) -> int:
    """A manual run; its commands live ``ttl_s`` (long by default: tests that are not about
    the deadman must not depend on how fast this machine steps)."""
    s.runner.deadman.ttl_s = ttl_s
    s.act(s.runner.select_robot(*START))
    return s.act(s.runner.start_run("driver", kind=RunKind.MANUAL))


def driving(s: Stepped) -> bool:
    return not s.coils.last_command.is_off


def test_the_deadman_zeroes_the_coils_within_its_bound_with_no_frame_arriving(
    rig: Stepped, monkeypatch: pytest.MonkeyPatch
) -> None:
    manual_run(rig, MANUAL_TTL_S)
    zeroed_at: list[float] = []
    real_zero = rig.coils.zero

    def zero() -> None:
        real_zero()
        zeroed_at.append(time.monotonic())

    monkeypatch.setattr(rig.coils, "zero", zero)
    cmd = rig.runner.manual_drive(RIGHT, 1.0, "driver")
    assert cmd is not None
    assert driving(rig) and rig.runner.status.coils_active  # at once, the last frame was good
    # and no frame arrives: only the watchdog can zero the coils
    assert rig.runner.deadman.zeroed.wait(5.0)
    refreshed, watchdog_zero = rig.runner.deadman.zeroes[-1]
    assert refreshed == cmd.t
    assert MANUAL_TTL_S <= watchdog_zero - cmd.t <= LATE_S
    assert zeroed_at and zeroed_at[0] - cmd.t <= LATE_S  # the coils' own zero, measured
    assert rig.coils.last_command.is_off and not rig.runner.status.coils_active
    assert rig.runner.status.state == RunState.RUNNING  # the run goes on; only the coils stop


def test_an_expired_command_never_drives_a_later_frame(rig: Stepped) -> None:
    run_id = manual_run(rig, MANUAL_TTL_S)
    rig.runner.manual_drive(DOWN, 1.0)
    assert rig.runner.deadman.zeroed.wait(5.0)
    applied, zeroed = rig.coils.apply_count, rig.coils.zero_count
    rig.steps(3)
    assert rig.coils.last_command.is_off
    assert rig.coils.apply_count == applied  # the old command is never sent again ...
    assert rig.coils.zero_count == zeroed + 3  # ... each frame zeroes instead
    rig.store.sync()
    assert [t.command for t in rig.store.telemetry(run_id)][-3:] == ["off"] * 3


def test_a_command_that_expires_in_flight_is_zeroed_under_the_coil_lock(rig: Stepped) -> None:
    manual_run(rig)
    rig.runner.manual_drive(RIGHT, 1.0)
    deadman = rig.runner.deadman
    # the frame read the command while it was live; it expires before the coils get it
    stop_in_flight = deadman.stop
    calls: list[str] = []
    real_apply = rig.coils.apply

    def apply(command: object) -> None:
        calls.append("apply")
        real_apply(command)  # type: ignore[arg-type]

    rig.coils.apply = apply  # type: ignore[method-assign]
    real_live = deadman.live

    def live_once_then_stopped() -> bool:
        ok = real_live()
        stop_in_flight()  # the operator lets go right after the first check
        return ok

    deadman.live = live_once_then_stopped  # type: ignore[method-assign]
    rig.steps(1)
    assert calls == ["apply"] and rig.coils.last_command.is_off
    assert not rig.runner.status.coils_active


def test_letting_go_zeroes_at_once_and_refreshing_keeps_driving(rig: Stepped) -> None:
    manual_run(rig)
    for _ in range(5):  # refreshed every frame: the command keeps driving
        rig.runner.manual_drive(RIGHT, 1.0)
        rig.steps(1)
        assert driving(rig)
    rig.runner.manual_drive(RIGHT, 0.0)  # speed 0: the key is released
    assert rig.coils.last_command.is_off and not rig.runner.status.coils_active
    assert rig.runner.deadman.current() is None


def test_the_estop_latch_blocks_manual_commands(rig: Stepped) -> None:
    manual_run(rig)
    rig.runner.manual_drive(RIGHT, 1.0)
    rig.steps(1)
    assert driving(rig)
    rig.runner.estop("viewer")
    assert rig.coils.last_command.is_off
    with pytest.raises(ActionRejected, match="E-stop"):
        rig.runner.manual_drive(RIGHT, 1.0)
    rig.steps(2)  # the E-stop ends the run between cycles; nothing drives the coils
    assert rig.coils.last_command.is_off
    assert rig.runner.status.run_id is None and rig.runner.deadman.run_id is None


def kind(s: Stepped) -> RunKind | None:
    return s.runner.run_kind


def test_manual_commands_need_a_running_manual_run(rig: Stepped) -> None:
    assert kind(rig) is None
    with pytest.raises(ActionRejected, match="no manual run"):
        rig.runner.manual_drive(RIGHT, 1.0)
    rig.start()  # an auto run
    assert kind(rig) is RunKind.AUTO
    with pytest.raises(ActionRejected, match="no manual run"):
        rig.runner.manual_drive(RIGHT, 1.0)
    rig.act(rig.runner.stop_run())
    manual_run(rig)
    assert kind(rig) is RunKind.MANUAL
    rig.act(rig.runner.pause())
    with pytest.raises(ActionRejected, match="paused"):
        rig.runner.manual_drive(RIGHT, 1.0)


def test_a_manual_run_needs_the_robot_but_no_target(rig: Stepped) -> None:
    with pytest.raises(ActionRejected, match="robot"):
        rig.act(rig.runner.start_run(kind=RunKind.MANUAL))
    assert rig.runner.status.targets == ()
    assert manual_run(rig) > 0


def test_a_manual_run_is_recorded_with_its_kind_telemetry_and_the_driven_motion(
    rig: Stepped,
) -> None:
    rig.act(rig.runner.set_targets([(300.0, 220.0)]))  # the navigator would go down-right
    run_id = manual_run(rig)
    x0 = rig.pipeline.world.snapshot().robot_pos.copy()
    for _ in range(20):
        rig.runner.manual_drive(RIGHT, 0.5, "driver")
        rig.steps(1)
    x1 = rig.pipeline.world.snapshot().robot_pos
    assert x1[0] - x0[0] > 20.0 and abs(x1[1] - x0[1]) < 5.0  # it went where it was driven
    rig.act(rig.runner.stop_run())
    rig.store.sync()
    assert rig.store.run_kind(run_id) == "manual"
    rows = rig.store.telemetry(run_id)
    assert len(rows) >= 20 and all(r.robot is not None for r in rows)
    sent = [r.command for r in rows if isinstance(r.command, CoilTelemetry)]
    assert len(sent) >= 19
    p = LoopParams()
    assert {c.frequency for c in sent} == {0.5 * p.frequency}
    assert all(math.isclose(c.alpha, RIGHT + math.pi / 2, abs_tol=1e-4) for c in sent)
    assert rig.store.get_run(run_id) is not None


def test_an_auto_run_is_recorded_as_auto(rig: Stepped) -> None:
    run_id = rig.start()
    rig.steps(2)
    assert rig.store.run_kind(run_id) == "auto"
    assert rig.store.run_kind(run_id + 99) is None


def test_a_store_from_before_the_kind_column_reads_its_runs_as_auto(tmp_path: Path) -> None:
    path = tmp_path / "old.sqlite3"
    db = sqlite3.connect(path)
    db.executescript(
        "CREATE TABLE runs (id INTEGER PRIMARY KEY AUTOINCREMENT, started_at REAL NOT NULL, "
        "ended_at REAL, status TEXT NOT NULL, reason TEXT, params TEXT NOT NULL, "
        "rig TEXT NOT NULL, software_version TEXT NOT NULL, targets TEXT NOT NULL, "
        "waypoints TEXT NOT NULL, operator TEXT, n_frames INTEGER NOT NULL DEFAULT 0);"
        "INSERT INTO runs (started_at, ended_at, status, reason, params, rig, software_version,"
        " targets, waypoints) VALUES (1.0, 2.0, 'success', 'done', '{}', '{}', 'v0', '[]', '[]');"
    )
    db.commit()
    db.close()
    store = Store(path)
    try:
        assert store.run_kind(1) == "auto"
        run = store.get_run(1)
        assert run is not None and run["status"] == "success"
    finally:
        store.close()
    columns = {r[1] for r in sqlite3.connect(path).execute("PRAGMA table_info(runs)")}
    assert "kind" in columns


def test_the_deadman_on_a_fake_clock_expires_after_its_ttl() -> None:
    now = [100.0]
    zeroes: list[str] = []
    deadman = Deadman(zeroes.append, ttl_s=0.1, clock=lambda: now[0])
    try:
        with pytest.raises(ActionRejected):
            deadman.refresh(RIGHT, 1.0, None)
        deadman.engage(7)
        cmd = deadman.refresh(RIGHT, 1.0, "op")
        assert cmd is not None and cmd.expires == pytest.approx(100.1)
        now[0] = 100.099
        assert deadman.live() and deadman.current() is cmd
        now[0] = 100.1
        assert not deadman.live() and deadman.current() is None
        deadman.refresh(DOWN, 0.5, "op")  # a refresh revives it
        assert deadman.live()
        deadman.refresh(DOWN, 0.0, "op")  # speed 0 is a stop: cleared, zeroed now
        # the watchdog waits in real time, so on a slow machine it may also have zeroed the
        # command that had expired on the fake clock (at 100.1): that is its job
        assert not deadman.live() and zeroes[-1] == "manual stop"
        assert set(zeroes[:-1]) <= {"deadman"}
    finally:
        deadman.close()


finite = st.floats(allow_nan=False, allow_infinity=False)


@given(
    heading=finite,
    speed=st.floats(0.0, 1.0),
    frequency=st.floats(1e-3, 1e4),
    amplitude=st.floats(1e-3, 1e3),
)
def test_every_manual_command_is_clamped_to_the_rigs_limits(
    heading: float, speed: float, frequency: float, amplitude: float
) -> None:
    params = LoopParams(frequency=frequency, amplitude=amplitude)
    field = ManualCommand(heading, speed, None, 0.0, 1.0).field(params)
    if speed == 0.0:
        assert field.is_off
        return
    assert 0.0 <= field.frequency <= MAX_FREQUENCY_HZ
    assert field.frequency == pytest.approx(min(speed * frequency, MAX_FREQUENCY_HZ))
    assert 0.0 < field.amplitude <= MAX_AMPLITUDE_MT
    wrapped = math.remainder(heading, 2.0 * math.pi)
    assert -math.pi <= wrapped <= math.pi
    assert field.heading == pytest.approx(wrapped, abs=1e-9)  # the same direction, wrapped


def test_a_refresh_drives_at_once_only_while_the_last_frame_saw_the_robot(rig: Stepped) -> None:
    manual_run(rig)  # its first frame was fresh and saw the robot
    rig.runner.manual_drive(RIGHT, 1.0)
    assert driving(rig) and rig.runner.status.coils_active  # no frame needed
    rig.runner.manual_drive(RIGHT, 0.0)
    rig.pipeline.hide_robot = True
    rig.steps(1)  # the robot is not found: the gate closes, the coils stay at zero
    rig.runner.manual_drive(RIGHT, 1.0)
    assert rig.coils.last_command.is_off and not rig.runner.status.coils_active
    rig.pipeline.hide_robot = False
    rig.steps(1)
    assert driving(rig)  # seen again: the frame drives the live command


def test_a_refresh_overtaken_by_the_stop_is_ignored(rig: Stepped) -> None:
    manual_run(rig)
    assert rig.runner.manual_drive(RIGHT, 1.0, "tab", seq=10) is not None
    assert rig.runner.manual_drive(RIGHT, 0.0, "tab", seq=12) is not None  # the stop
    assert rig.runner.manual_drive(RIGHT, 1.0, "tab", seq=11) is None  # sent before it
    assert rig.coils.last_command.is_off and rig.runner.deadman.current() is None
    assert rig.runner.manual_drive(RIGHT, 1.0, "other", seq=1) is not None  # per client
    assert driving(rig)


def _closest_approach(s: Stepped, assist: bool, frames: int = 150) -> float:
    """Drive right from START, straight at the static cell at (320, 60) [px], refreshing every
    frame; the least clearance between the robot's and the cell's edges [px]."""
    manual_run(s)
    assert s.rig.world is not None
    cell = s.rig.world.snapshot()
    centre, radius = cell.obstacle_pos[0], float(cell.obstacle_radius[0])
    assert tuple(centre) == (320.0, 60.0)
    least = math.inf
    for _ in range(frames):
        s.runner.manual_drive(RIGHT, 1.0, "driver", assist=assist)
        s.steps(1)
        snap = s.rig.world.snapshot()
        gap = math.dist(snap.robot_pos, centre) - radius - snap.robot_radius
        least = min(least, gap)
    return least


def test_the_assist_keeps_a_manual_drive_off_an_obstacle(tmp_path: Path) -> None:
    """Unassisted, the robot runs into the cell it is driven at; assisted, the collision
    veto turns it away in time and it never touches it (and the drive goes on past it)."""
    plain, assisted = Stepped(tmp_path / "plain"), Stepped(tmp_path / "assisted")
    try:
        assert _closest_approach(plain, assist=False) < 0.5
        assert _closest_approach(assisted, assist=True) > 0.0
        assert assisted.rig.world is not None
        assert assisted.rig.world.snapshot().robot_pos[0] > 320.0
    finally:
        plain.close()
        assisted.close()
