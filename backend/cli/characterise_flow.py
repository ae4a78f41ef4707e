"""``parkour characterise flow``: net velocity against the flow rate, upstream and downstream,
at one or more field frequencies (Fig. 8G: 20, 40 and 60 Hz), with the fitted model
``V = v_roll(f) ∓ c φ ū``, on the simulated rig or a real one (registered by
:mod:`backend.cli.characterise_cmd`).

On the simulated rig (the default) the robot rolls in the straight channel of Fig. 8A
(:func:`hardware.sim.scenes.flow_channel`) fed by a :class:`~hardware.sim.pump.SimPump`, so the
fit recovers the rolling preset's flow coupling through the product's camera → perception →
tracking path; the flow profile φ at the robot comes from the simulated channel.  On a real rig
(``--rig rig.toml`` with a ``[pump]`` section) give the robot's position with ``--robot X,Y``,
its radius with ``--radius-um``, and φ with ``--profile-factor`` (1 near the middle of a wide,
shallow channel); the flow must run along ``--axis-deg`` in the image.  Prints the samples and
the fit; ``--out DIR`` also writes ``flow.csv`` and ``flow.png``.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from backend.characterise.field_rig import DirectRig, RobotNotTracked
from backend.characterise.flow_model import FitError, FlowFit, fit_flow_model, model_velocity
from backend.characterise.flow_sweep import FlowPump, FlowRig, FlowSample, FlowSweepConfig
from backend.cli.errors import EXIT_OK, UsageError
from hardware.protocols import Camera, CoilDriver, DeviceFault, mean_flow_speed

if TYPE_CHECKING:
    from backend.vision.perceive import Perceiver

#: Default mean flow speeds [µm/s]: up to 1.5 × the paper's ≈ 400 µm/s (Fig. 7H).
DEFAULT_SPEEDS_UM_S = (0.0, 150.0, 300.0, 450.0, 600.0)
DEFAULT_FREQS = "20,40,60"


def register_flow(kinds: Any) -> None:
    s = kinds.add_parser("flow", help="net velocity against flow rate, up- and downstream")
    s.add_argument("--rig", default="sim", help='"sim" (default) or a rig config TOML')
    s.add_argument("--preset", default="flow-40hz", help="sim rolling preset")
    s.add_argument("--depth-um", type=float, default=200.0, help="sim channel depth [µm]")
    s.add_argument("--robot", metavar="X,Y", help="the robot's position on a real rig [px]")
    s.add_argument("--radius-um", type=float, default=None, help="bead radius R [µm]")
    s.add_argument("--profile-factor", type=float, default=1.0,
                   help="real rig: local flow at the robot / mean flow speed")  # fmt: skip
    s.add_argument("--rates", default=None, metavar="Q1,Q2,...",
                   help="flow rates [µL/min] (default: mean flow speeds 0-600 µm/s)")  # fmt: skip
    s.add_argument("--freqs", default=DEFAULT_FREQS, metavar="F1,F2,...",
                   help=f"field frequencies [Hz] (default {DEFAULT_FREQS}: Fig. 8G's)")  # fmt: skip
    s.add_argument("--amplitude", type=float, default=5.0, help="field amplitude B0 [mT]")
    s.add_argument("--axis-deg", type=float, default=0.0, help="downstream in the image [°]")
    s.add_argument("--frames", type=int, default=30, help="frames measured per leg")
    s.add_argument("--settle", type=int, default=5, help="frames discarded per leg")
    s.add_argument("--out", type=Path, default=None, metavar="DIR", help="CSV and plot here")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    _check(args)
    freqs = _freqs(args.freqs)
    rig, click, radius_px, truth, close = _build(args, freqs)
    try:
        rates = _rates(args.rates, rig)
        config = FlowSweepConfig(rates, freqs, args.amplitude, args.frames, args.settle,
                                 math.radians(args.axis_deg))  # fmt: skip
        samples = _sweep(rig, click, radius_px, config)
    finally:
        close()
    try:
        fit = fit_flow_model(
            [s.velocity_um_s for s in samples],
            [s.mean_speed_um_s for s in samples],
            [s.upstream for s in samples],
            [s.frequency_hz for s in samples],
            [s.profile for s in samples],
        )
    except FitError as exc:
        raise UsageError(f"cannot fit the flow model: {exc}") from None
    if args.out is not None:
        _write(args.out, samples, fit)
    if args.json:
        sim = None if truth is None else asdict(truth)
        doc = {"samples": [asdict(s) for s in samples], "fit": asdict(fit), "simulator": sim}
        print(json.dumps(doc))
        return EXIT_OK
    _print(samples, fit, truth)
    return EXIT_OK


def _check(args: argparse.Namespace) -> None:
    if args.frames < 3 or args.settle < 0:
        raise UsageError("--frames must be at least 3 and --settle not negative")
    for name in ("amplitude", "depth_um", "profile_factor"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0):
            raise UsageError(f"--{name.replace('_', '-')} must be a positive number")
    if not math.isfinite(args.axis_deg):
        raise UsageError("--axis-deg must be a finite angle [°]")


def _freqs(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"--freqs must be comma-separated numbers [Hz], not {text!r}") from None
    if not all(math.isfinite(f) and 0 < f <= 1000 for f in values) or len(set(values)) < len(
        values
    ):
        raise UsageError("--freqs must be distinct frequencies in (0, 1000] Hz")
    return values


def _rates(text: str | None, rig: Devices) -> tuple[float, ...]:
    if text is None:  # the default speeds, as rates through this channel
        unit = rig.mean_speed(1.0)  # [µm/s] per µL/min
        return tuple(round(u / unit, 4) for u in DEFAULT_SPEEDS_UM_S)
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"--rates must be comma-separated numbers [µL/min], not {text!r}") from (
            None
        )
    if len(values) < 2 or not all(math.isfinite(q) and 0 <= q <= 1e5 for q in values):
        raise UsageError("--rates must be 2 or more flow rates in [0, 100000] µL/min")
    return values


def _sweep(
    rig: Devices, click: tuple[float, float], radius_px: float | None, config: FlowSweepConfig
) -> list[FlowSample]:
    from backend.characterise.flow_sweep import sweep_flow
    from backend.vision.config import PerceptionConfig, RobotConfig
    from backend.vision.perceive import Perceiver

    perceiver = Perceiver(PerceptionConfig(robot=RobotConfig(radius=radius_px)))
    try:
        perceiver.select_robot(click)
        perceiver.process(rig.camera.read(2.0))
        return sweep_flow(rig.flow_rig(perceiver), config)
    except RobotNotTracked as exc:
        raise UsageError(str(exc)) from None
    except DeviceFault as exc:
        raise UsageError(f"device fault: {exc}; coils at zero") from None


@dataclass(frozen=True, slots=True)
class Truth:
    """The simulator's own parameters: c, v_roll [µm/s] at each swept frequency (ascending),
    and the channel's cross-section [µm²]."""

    flow_coupling: float
    v_roll_um_s: tuple[float, ...]
    channel_area_um2: float


@dataclass(frozen=True, slots=True)
class Devices:
    """The sweep's devices, image scale [µm/px], ū [µm/s] of a rate [µL/min] and φ at a point."""

    camera: Camera
    coils: CoilDriver
    pump: FlowPump
    um_per_px: float
    mean_speed: Callable[[float], float]
    profile: Callable[[tuple[float, float]], float]

    def flow_rig(self, perceiver: Perceiver) -> FlowRig:
        field = DirectRig(self.camera, self.coils, perceiver)
        return FlowRig(field, self.pump, self.um_per_px, self.mean_speed, self.profile)


#: The devices, the robot's click [px], R [px] (None: measured), the truth, and the closer.
Built = tuple[Devices, tuple[float, float], float | None, Truth | None, Callable[[], None]]


def _build(args: argparse.Namespace, freqs: tuple[float, ...]) -> Built:
    return _sim(args, freqs) if args.rig == "sim" else _real(args)


def _sim(args: argparse.Namespace, freqs: tuple[float, ...]) -> Built:
    from hardware.sim.camera import SimCamera
    from hardware.sim.coils import SimCoils
    from hardware.sim.pump import SimPump
    from hardware.sim.render import Renderer
    from hardware.sim.robot import PRESETS, rolling_speed
    from hardware.sim.scenes import flow_channel

    if args.preset not in PRESETS:
        raise UsageError(f"unknown preset {args.preset!r}; choose one of {', '.join(PRESETS)}")
    world = flow_channel(0, preset=args.preset).world
    camera = SimCamera(world, Renderer.for_world(world), mode="lockstep")
    coils, pump = SimCoils(world), SimPump(world, depth_um=args.depth_um)
    rig = Devices(camera, coils, pump, world.robot.scale.um_per_px,
                  pump.channel.mean_speed_um_s, pump.profile)  # fmt: skip
    params = world.robot.params
    rolls = tuple(rolling_speed(params, f) for f in sorted(freqs))
    truth = Truth(params.flow_coupling, rolls, pump.channel.area_um2)
    click = (float(world.robot.pos[0]), float(world.robot.pos[1]))

    def close() -> None:
        _close(coils, pump, camera)

    return rig, click, world.robot.radius_px, truth, close


def _real(args: argparse.Namespace) -> Built:
    from backend.cli.detect_cmd import parse_click
    from backend.rig import build_rig
    from backend.settings import Settings

    if args.robot is None or args.radius_um is None:
        raise UsageError("a real rig needs --robot X,Y (its position [px]) and --radius-um")
    rig = build_rig(Settings(rig=args.rig))
    if rig.pump is None or rig.channel_area_um2 is None:
        rig.close()
        raise UsageError(f"{args.rig} has no [pump] section: nothing sets the flow")
    area, phi = rig.channel_area_um2, args.profile_factor
    flow_rig = Devices(rig.camera, rig.coils, rig.pump, rig.um_per_px,
                       lambda q: mean_flow_speed(q, area), lambda p: phi)  # fmt: skip
    return flow_rig, parse_click(args.robot), None, None, rig.close


def _close(coils: Any, pump: Any, camera: Any) -> None:
    try:
        coils.zero()
        coils.close()
    finally:
        pump.close()
        camera.close()


def _print(samples: list[FlowSample], fit: FlowFit, truth: Truth | None) -> None:
    print(f"{'Q [µL/min]':>11} {'ū [µm/s]':>9} {'f [Hz]':>7} {'leg':>10} {'V [µm/s]':>9} "
          f"{'model':>8}")  # fmt: skip
    for s in samples:
        v = float(model_velocity([s.mean_speed_um_s], [s.upstream], fit.v_roll_at(s.frequency_hz),
                                 fit.coupling, [s.profile])[0])  # fmt: skip
        leg = "upstream" if s.upstream else "downstream"
        print(f"{s.rate_ul_min:11.4g} {s.mean_speed_um_s:9.1f} {s.frequency_hz:7g} {leg:>10} "
              f"{s.velocity_um_s:9.2f} {v:8.2f}")  # fmt: skip
    print(
        f"fit: coupling c = {fit.coupling:.4f} (profile φ = {fit.profile:.2f}; "
        f"k = c·φ = {fit.coupling_mean:.4f} against ū), RMS residual {fit.rms_um_s:.2f} µm/s"
    )
    for f, v, stall in zip(fit.frequencies_hz, fit.v_roll_um_s, fit.stall_um_s, strict=True):
        at = "" if stall is None else f", upstream stalls at ū ≈ {stall:.0f} µm/s"
        print(f"  {f:g} Hz: v_roll = {v:.1f} µm/s{at}")
    if truth is not None:
        at = ", ".join(f"{v:.1f}" for v in truth.v_roll_um_s)
        print(f"simulator: c = {truth.flow_coupling:.4f}, v_roll = {at} µm/s")


def _write(out: Path, samples: list[FlowSample], fit: FlowFit) -> None:
    """``flow.csv`` and ``flow.png``: the characterisation protocol's points and figure."""
    from backend.experiments.sweep_report import points_csv, sweep_figure
    from backend.experiments.sweep_result import FlowResult, flow_parameters, flow_point

    result = FlowResult(points=[flow_point(s) for s in samples],
                        parameters=flow_parameters(fit), rms_um_s=fit.rms_um_s)  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    (out / "flow.csv").write_text(points_csv(result))
    (out / "flow.png").write_bytes(
        sweep_figure(result, "png", "velocity against flow (cf. Fig. 8G)")
    )
