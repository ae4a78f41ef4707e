"""The flow sweep on the simulated rig (paper Fig. 8G), through camera → perception →
tracking and the SimPump, recovers the simulator's flow coupling, and leaves the coils at zero
and the pump stopped."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from backend.characterise.field_rig import DirectRig
from backend.characterise.flow_sweep import FlowRig, FlowSample, FlowSweepConfig, sweep_flow
from backend.cli.main import main
from backend.vision.config import PerceptionConfig, RobotConfig
from backend.vision.perceive import Perceiver
from hardware.protocols import PumpFault
from hardware.sim.camera import SimCamera
from hardware.sim.coils import SimCoils
from hardware.sim.pump import SimPump
from hardware.sim.render import Renderer
from hardware.sim.robot import PRESETS, rolling_speed
from hardware.sim.scenes import flow_channel

FAST = ["--frames", "10", "--settle", "2"]
FREQS = (20.0, 60.0)


def test_sim_sweep_recovers_the_flow_coupling(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["characterise", "flow", "--freqs", "20,60", *FAST, "--json", "--out", str(tmp_path)]
    assert main(args) == 0
    doc = json.loads(capsys.readouterr().out)
    truth = PRESETS["flow-40hz"]
    fit = doc["fit"]
    assert fit["coupling"] == pytest.approx(truth.flow_coupling, rel=0.10)  # the bound
    assert fit["coupling"] == pytest.approx(truth.flow_coupling, rel=0.03)  # what it achieves
    assert fit["frequencies_hz"] == list(FREQS)
    rolls = [rolling_speed(truth, f) for f in FREQS]
    assert fit["v_roll_um_s"] == pytest.approx(rolls, rel=0.03)
    assert doc["simulator"]["v_roll_um_s"] == pytest.approx(rolls)
    assert fit["profile"] == pytest.approx(1.5, rel=0.01)  # the robot rolls on the axis
    assert doc["simulator"]["flow_coupling"] == truth.flow_coupling
    samples = doc["samples"]
    speeds = [s["mean_speed_um_s"] for s in samples]
    assert speeds == pytest.approx(sorted([0, 150, 300, 450, 600] * 4), abs=0.5)
    assert [s["frequency_hz"] for s in samples] == [20, 20, 60, 60] * 5
    assert [s["upstream"] for s in samples] == [True, False] * 10
    up = [s["velocity_um_s"] for s in samples if s["upstream"] and s["frequency_hz"] == 20]
    assert up == sorted(up, reverse=True) and up[-1] < 0 < up[0]  # upstream stalls (Fig. 8E)
    with (tmp_path / "flow.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 20 and rows[0]["leg"] == "upstream" and rows[0]["frequency_hz"] == "20.0"
    assert (tmp_path / "flow.png").stat().st_size > 1000


def test_a_different_preset_gives_a_different_v_roll(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["characterise", "flow", "--preset", "no-flow-35hz", "--freqs", "35", "--rates",
            "0,1.08", *FAST, "--json"]  # fmt: skip
    assert main(args) == 0
    fit = json.loads(capsys.readouterr().out)["fit"]
    assert fit["v_roll_um_s"] == pytest.approx([65.0], rel=0.03)
    assert fit["coupling"] == pytest.approx(PRESETS["no-flow-35hz"].flow_coupling, rel=0.05)


@pytest.mark.parametrize(
    ("extra", "reason"),
    [
        (["--rates", "1,abc"], "comma-separated numbers"),
        (["--rates", "1"], "2 or more flow rates"),
        (["--rates", "0,-1"], "2 or more flow rates"),
        (["--frames", "2"], "at least 3"),
        (["--freqs", "nan"], "(0, 1000] Hz"),
        (["--freqs", "40,40"], "distinct"),
        (["--freqs", "40,x"], "comma-separated numbers [Hz]"),
        (["--depth-um", "0"], "--depth-um must be a positive"),
        (["--preset", "nope"], "unknown preset"),
        (["--rig", "rig.toml"], "needs --robot"),
    ],
)
def test_bad_arguments_exit_2_with_a_reason(
    extra: list[str], reason: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["characterise", "flow", *extra]) == 2
    assert reason in capsys.readouterr().err


def _sim_flow_rig() -> tuple[FlowRig, SimCoils, SimPump]:
    world = flow_channel(0).world
    camera = SimCamera(world, Renderer.for_world(world), mode="lockstep")
    coils, pump = SimCoils(world), SimPump(world)
    perceiver = Perceiver(PerceptionConfig(robot=RobotConfig(radius=world.robot.radius_px)))
    perceiver.select_robot((float(world.robot.pos[0]), float(world.robot.pos[1])))
    perceiver.process(camera.read(2.0))
    rig = FlowRig(DirectRig(camera, coils, perceiver), pump, world.robot.scale.um_per_px,
                  pump.channel.mean_speed_um_s, pump.profile)  # fmt: skip
    return rig, coils, pump


def test_the_sweep_ends_with_the_coils_at_zero_and_the_pump_stopped() -> None:
    rig, coils, pump = _sim_flow_rig()
    config = FlowSweepConfig((0.0, 1.0), (20.0, 40.0), frames=5, settle_frames=1)
    seen: list[FlowSample] = []
    samples = sweep_flow(rig, config, seen.append)
    assert seen == samples and len(samples) == 8
    assert coils.last_command.is_off and not pump.status().running and pump.stop_count >= 1


def test_a_pump_that_stops_answering_ends_the_sweep_with_the_coils_at_zero() -> None:
    rig, coils, pump = _sim_flow_rig()
    done: list[FlowSample] = []

    def die(sample: FlowSample) -> None:
        done.append(sample)
        pump.dead = True  # the pump goes silent after the first leg

    with pytest.raises(PumpFault, match="no reply"):
        sweep_flow(rig, FlowSweepConfig((0.5, 1.0), frames=4, settle_frames=0), die)
    assert len(done) == 2 and coils.last_command.is_off
