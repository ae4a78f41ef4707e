"""Helpers for runner tests: a sim runner on the small test world."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from backend.loop.runner import Runner, RunnerConfig
from backend.recording.store import Store
from backend.settings import Settings
from hardware.sim.coils import SimCoils
from tests.backend.fakes import FaultyCamera, StraightLinePipeline, make_rig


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
        cfg = RunnerConfig(lost_robot_frames=lost_frames, camera_timeout_s=0.2, rig={"t": 1})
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
