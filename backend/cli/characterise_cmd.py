"""``parkour characterise speed``: speed against rotation frequency, with the fitted rolling
model and its step-out (paper Fig. 8D), on the simulated rig or a real one.  (``parkour
characterise flow``, net velocity against the flow rate, Fig. 8G, is in
:mod:`backend.cli.characterise_flow`.)

On the simulated rig (the default) the robot rolls in an empty arena with the chosen rolling
preset, so the fit recovers the preset's κ and f_so through the product's camera → perception
→ tracking path.  On a real rig (``--rig rig.toml``) give the robot's position with
``--robot X,Y``; the coils go to zero between frequencies and at the end.  Prints the samples
and the fit; ``--out DIR`` also writes ``speed.csv`` and ``speed.png``.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

from backend.characterise.field_rig import RobotNotTracked
from backend.characterise.speed_model import FitError, SpeedFit, fit_speed_model, model_speed
from backend.characterise.speed_sweep import SpeedSample, SweepConfig
from backend.cli.characterise_flow import register_flow
from backend.cli.errors import EXIT_OK, UsageError

DEFAULT_FREQS = "5,10,20,30,40,50,55,60,65,70,80,90,100"


def register(sub: Any) -> None:
    p = sub.add_parser(
        "characterise", help="characterise the robot: speed vs frequency, velocity vs flow"
    )
    kinds = p.add_subparsers(dest="what", required=True, metavar="WHAT")
    register_flow(kinds)
    add_speed(
        kinds.add_parser("speed", help="speed against rotation frequency, fitted with step-out")
    )


def add_speed(s: argparse.ArgumentParser) -> None:
    """The speed sweep's arguments and handler (``characterise speed``, ``calibrate speed``)."""
    s.add_argument("--rig", default="sim", help='"sim" (default) or a rig config TOML')
    s.add_argument("--preset", default="characterisation", help="sim rolling preset")
    s.add_argument("--robot", metavar="X,Y", help="the robot's position on a real rig [px]")
    s.add_argument("--radius-um", type=float, default=None, help="bead radius R [µm]")
    s.add_argument("--freqs", default=DEFAULT_FREQS, metavar="F1,F2,...", help="[Hz]")
    s.add_argument("--amplitude", type=float, default=5.0, help="field amplitude B0 [mT]")
    s.add_argument("--frames", type=int, default=40, help="frames measured per frequency")
    s.add_argument("--settle", type=int, default=5, help="frames discarded per frequency")
    s.add_argument("--out", type=Path, default=None, metavar="DIR", help="CSV and plot here")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=run)


def _freqs(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"--freqs must be comma-separated numbers [Hz], not {text!r}") from None
    if not values or not all(math.isfinite(f) and 0 < f <= 1000 for f in values):
        raise UsageError("--freqs must be frequencies in (0, 1000] Hz")
    return values


def run(args: argparse.Namespace) -> int:
    if args.frames < 3 or args.settle < 0:
        raise UsageError("--frames must be at least 3 and --settle not negative")
    if not (math.isfinite(args.amplitude) and args.amplitude > 0):
        raise UsageError("--amplitude must be a positive field [mT]")
    config = SweepConfig(_freqs(args.freqs), args.amplitude, args.frames, args.settle)
    samples, radius_um = _sweep(args, config)
    try:
        fit = fit_speed_model(
            [s.frequency_hz for s in samples], [s.speed_um_s for s in samples], radius_um
        )
    except FitError as exc:
        raise UsageError(f"cannot fit the speed model: {exc}") from None
    if args.out is not None:
        _write(args.out, samples, fit, radius_um)
    if args.json:
        doc = {"radius_um": radius_um, "samples": [asdict(s) for s in samples], "fit": asdict(fit)}
        print(json.dumps(doc))
        return EXIT_OK
    print(f"{'f [Hz]':>8} {'v [µm/s]':>10} {'model':>8}")
    for s in samples:
        v = float(model_speed([s.frequency_hz], fit.kappa, fit.step_out_hz, radius_um)[0])
        print(f"{s.frequency_hz:8.1f} {s.speed_um_s:10.2f} {v:8.2f}")
    reached = "" if fit.step_out_hz < max(config.frequencies_hz) else " (not reached: a bound)"
    print(
        f"fit: κ = {fit.kappa:.4f}, step-out f_so = {fit.step_out_hz:.1f} Hz{reached}, "
        f"top speed {fit.top_speed_um_s:.1f} µm/s, RMS residual {fit.rms_um_s:.2f} µm/s"
    )
    return EXIT_OK


def _sweep(args: argparse.Namespace, config: SweepConfig) -> tuple[list[SpeedSample], float]:
    from backend.characterise.field_rig import DirectRig
    from backend.characterise.speed_sweep import sweep_speed
    from backend.vision.config import PerceptionConfig, RobotConfig
    from backend.vision.perceive import Perceiver

    if args.rig == "sim":
        camera, coils, um_per_px, click, radius_px, radius_um = _sim_rig(args.preset)
    else:
        camera, coils, um_per_px, click, radius_px, radius_um = _real_rig(args)
    perceiver = Perceiver(PerceptionConfig(robot=RobotConfig(radius=radius_px)))
    try:
        perceiver.select_robot(click)
        perceiver.process(camera.read(2.0))
        return sweep_speed(DirectRig(camera, coils, perceiver), um_per_px, config), radius_um
    except RobotNotTracked as exc:
        raise UsageError(str(exc)) from None
    finally:
        coils.zero()
        coils.close()
        camera.close()


SimParts = tuple[Any, Any, float, tuple[float, float], float | None, float]


def _sim_rig(preset: str) -> SimParts:
    import numpy as np

    from hardware.sim.camera import SimCamera
    from hardware.sim.coils import SimCoils
    from hardware.sim.disks import Disks
    from hardware.sim.render import Renderer
    from hardware.sim.robot import PRESETS, RollingRobot, Scale
    from hardware.sim.world import World

    if preset not in PRESETS:
        raise UsageError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    params, radius_px, size = PRESETS[preset], 10.0, (1600, 400)
    centre = (size[0] / 2, size[1] / 2)
    scale = Scale.for_robot(params.radius_um, radius_px)
    robot = RollingRobot(np.asarray(centre), radius_px, scale, params)
    world = World(size, robot, Disks.empty(), seed=0)
    camera = SimCamera(world, Renderer.for_world(world), mode="lockstep")
    return camera, SimCoils(world), scale.um_per_px, centre, radius_px, params.radius_um


def _real_rig(args: argparse.Namespace) -> SimParts:
    from backend.cli.detect_cmd import parse_click
    from backend.rig import build_rig
    from backend.settings import Settings

    if args.robot is None or args.radius_um is None:
        raise UsageError("a real rig needs --robot X,Y (its position [px]) and --radius-um")
    rig = build_rig(Settings(rig=args.rig))
    return rig.camera, rig.coils, rig.um_per_px, parse_click(args.robot), None, args.radius_um


def _write(out: Path, samples: list[SpeedSample], fit: SpeedFit, radius_um: float) -> None:
    """``speed.csv`` and ``speed.png``: the characterisation protocol's points and figure."""
    from backend.experiments.sweep_report import points_csv, sweep_figure
    from backend.experiments.sweep_result import SpeedResult, speed_parameters, speed_point

    points, parameters = [speed_point(s) for s in samples], speed_parameters(fit, radius_um)
    result = SpeedResult(radius_um=radius_um, points=points, parameters=parameters,
                         rms_um_s=fit.rms_um_s)  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    (out / "speed.csv").write_text(points_csv(result))
    (out / "speed.png").write_bytes(
        sweep_figure(result, "png", "speed against frequency (cf. Fig. 8D)")
    )
