"""The sim rig has a simulated pump where its scene has a channel, and closing the rig stops it."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import pytest

from backend.rig import build_rig
from backend.settings import Settings
from hardware.sim.pump import SimPump


def test_a_channel_scene_comes_with_a_pump(tmp_path: Path) -> None:
    settings = Settings(data_dir=tmp_path, sim_scene="channel", sim_camera_mode="free",
                        pipeline="tests.backend.fakes:build_pipeline")  # fmt: skip
    rig = build_rig(settings)
    try:
        assert isinstance(rig.pump, SimPump) and rig.pump.world is rig.world
        assert rig.channel_area_um2 == pytest.approx(rig.pump.channel.area_um2)
        assert rig.frame_size == (1600, 400) and rig.info["scene"] == "channel"
        rig.pump.set_flow(0.5)
    finally:
        rig.close()
    assert rig.pump.closed and not rig.pump.status().running


@pytest.mark.parametrize(("scene", "has_pump"), [("phantom", True), ("dense", False)])
def test_only_scenes_with_a_channel_have_a_pump(
    scene: Literal["phantom", "dense"], has_pump: bool, tmp_path: Path
) -> None:
    settings = Settings(data_dir=tmp_path, sim_scene=scene, sim_camera_mode="free",
                        pipeline="tests.backend.fakes:build_pipeline")  # fmt: skip
    rig = build_rig(settings)
    try:
        assert (rig.pump is not None) is has_pump
        if rig.pump is not None:
            assert rig.pump.status().running  # the phantom's flow, as a rate
    finally:
        rig.close()
