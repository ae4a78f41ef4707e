"""Helpers for runner tests: a sim runner on the small test world."""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import Future
from pathlib import Path
from typing import TypeVar

from backend.loop.runner import Runner, RunnerConfig
from backend.loop.status import RunnerObserver
from backend.recording.store import Store
from backend.settings import Settings
from benchmarks._blockers import fill_the_disk as fill_the_disk  # shared with the bench
from benchmarks._blockers import space_comes_back as space_comes_back
from hardware.sim.coils import SimCoils
from tests.backend.fakes import FaultyCamera, StraightLinePipeline, make_rig

T = TypeVar("T")


def wait_until(pred: Callable[[], object], timeout: float = 10.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return
        time.sleep(0.01)
    raise AssertionError(f"timed out waiting for {what}")


class Bench:
    """A running Runner plus handles on its parts."""

    def __init__(self, tmp: Path, lost_frames: int = 5) -> None:
        self.settings = Settings(data_dir=tmp, frontend_dir=tmp / "none")
        self.rig = make_rig(self.settings)
        self.store = Store(tmp / "db.sqlite3", batch_rows=10, flush_s=0.2)
        pipeline, camera, coils = self.rig.build_pipeline(), self.rig.camera, self.rig.coils
        assert isinstance(pipeline, StraightLinePipeline) and isinstance(camera, FaultyCamera)
        assert isinstance(coils, SimCoils)
        self.pipeline, self.camera, self.coils = pipeline, camera, coils
        cfg = RunnerConfig(lost_robot_frames=lost_frames, camera_timeout_s=1.0, rig={"t": 1})
        self.runner = Runner(self.camera, self.coils, self.pipeline, self.store, cfg)
        self.runner.start()

    def arm(self, targets: list[tuple[float, float]] | None = None) -> None:
        from tests.backend.fakes import GOAL, START

        self.runner.select_robot(*START).result(5)
        self.runner.set_targets(targets or [GOAL]).result(5)

    def start(self) -> int:
        self.arm()
        return self.runner.start_run("tester").result(5)

    def close(self) -> None:
        self.runner.close()
        self.rig.close()
        self.store.close()


class Stepped:
    """A Runner *without* its worker thread, driven one cycle at a time with ``step_once()`` on
    a lockstep sim camera (every read is the world's next frame): no polling, no timing."""

    def __init__(
        self,
        tmp: Path,
        lost_frames: int = 5,
        store: Store | None = None,
        observer: RunnerObserver | None = None,
    ) -> None:
        self.settings = Settings(data_dir=tmp, frontend_dir=tmp / "none")
        self.rig = make_rig(self.settings, mode="lockstep")
        self.store = store or Store(tmp / "db.sqlite3", batch_rows=10, flush_s=0.05)
        pipeline, coils = self.rig.build_pipeline(), self.rig.coils
        assert isinstance(pipeline, StraightLinePipeline) and isinstance(coils, SimCoils)
        self.pipeline, self.coils = pipeline, coils
        cfg = RunnerConfig(
            lost_robot_frames=lost_frames, camera_timeout_s=1.0, rig={"t": 1},
            monotonic_clock=self.rig.monotonic_clock,  # lockstep frames carry simulated time
        )  # fmt: skip
        self.runner = Runner(self.rig.camera, coils, pipeline, self.store, cfg, observer)

    def act(self, fut: Future[T]) -> T:
        """Run one cycle (which applies the queued action) and return the action's result."""
        self.runner.step_once()
        return fut.result(0)

    def steps(self, n: int) -> None:
        for _ in range(n):
            self.runner.step_once()

    def start(self, targets: list[tuple[float, float]] | None = None) -> int:
        from tests.backend.fakes import GOAL, START

        self.act(self.runner.select_robot(*START))
        self.act(self.runner.set_targets(targets or [GOAL]))
        return self.act(self.runner.start_run("tester"))

    def close(self) -> None:
        self.runner.close()
        self.rig.close()
        self.store.close()
