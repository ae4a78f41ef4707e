"""``parkour rig``: operator checks of the real rig.

``parkour rig check`` lists serial ports and cameras, performs the firmware handshake (and the
syringe pump's, with a ``[pump]``) and prints the Helmholtz calibration.  ``parkour rig field``
applies one rotating field (eq:B_original) for a few seconds and always ends at zero, also on
Ctrl-C or a fault.
"""

from __future__ import annotations

import argparse
import glob
import math
import signal
import sys
import threading
import time
from typing import TYPE_CHECKING, Any

from backend.cli.errors import UsageError

if TYPE_CHECKING:
    from hardware.coils.arduino import ArduinoCoils
    from hardware.rig_config import RigConfig


def register(subparsers: Any) -> None:
    rig = subparsers.add_parser("rig", help="check and exercise the real rig (camera, coils)")
    sub = rig.add_subparsers(dest="rig_command", required=True, metavar="ACTION")
    check = sub.add_parser("check", help="list ports and cameras, handshake, print calibration")
    _common(check)
    check.add_argument("--no-camera", action="store_true", help="skip opening the camera")
    check.add_argument(
        "--watchdog", action="store_true", help="also prove the firmware watchdog (0.2 mT)"
    )
    check.set_defaults(func=run_check)
    field = sub.add_parser("field", help="manual rotating-field test; always ends at zero")
    _common(field)
    field.add_argument("--alpha", type=float, required=True, help="axis azimuth α [deg]")
    field.add_argument("--beta", type=float, default=90.0, help="axis tilt β [deg] (90: roll)")
    field.add_argument("--freq", type=float, required=True, help="rotation frequency f [Hz]")
    field.add_argument("--amplitude", type=float, required=True, help="amplitude B0 [mT]")
    field.add_argument("--seconds", type=float, default=2.0, help="duration [s]")
    field.set_defaults(func=run_field)


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", help="rig TOML (default: $PARKOUR_RIG_CONFIG or built-in)")
    parser.add_argument("--port", help="serial port, overrides the config (or 'auto')")


def _config(args: argparse.Namespace) -> RigConfig:
    from pydantic import ValidationError

    from hardware.rig_config import load_rig_config

    try:
        cfg = load_rig_config(args.config)
    except (FileNotFoundError, ValidationError) as exc:
        raise UsageError(str(exc).splitlines()[0]) from exc
    if args.port:
        cfg = cfg.model_copy(update={"serial": cfg.serial.model_copy(update={"port": args.port})})
    return cfg


def _open_coils(cfg: RigConfig) -> ArduinoCoils:
    from hardware.coils.arduino import ArduinoCoils

    coils = ArduinoCoils(cfg.serial.port, cfg.helmholtz(), cfg.link_timing())
    coils.subscribe(
        lambda e: print(f"  event: {e.kind.value}: {e.message}") if e.is_fault else None
    )
    return coils


def run_check(args: argparse.Namespace) -> int:
    from hardware.coils.ports import list_serial_ports
    from hardware.protocols import DeviceFault

    cfg = _config(args)
    print("serial ports:")
    ports = list_serial_ports()
    for port in ports:
        print(f"  {port}")
    if not ports:
        print("  (none)")
    _print_cameras()
    ok = True
    if not args.no_camera:
        ok = _check_camera(cfg) and ok
    print(f"coil controller ({cfg.serial.port}):")
    try:
        coils = _open_coils(cfg)
    except DeviceFault as exc:
        print(f"  FAILED: {exc}")
        coils, ok = None, False
    if coils is not None:
        try:
            _check_coils(coils, args.watchdog)
        except DeviceFault as exc:
            print(f"  FAILED: {exc}")
            ok = False
        finally:
            coils.close()
    ok = _check_pump(cfg) and ok
    _print_calibration(cfg)
    return 0 if ok else 1


def _check_pump(cfg: RigConfig) -> bool:
    """The ``[pump]``'s handshake (identity, syringe), then stopped and closed."""
    from hardware.protocols import DeviceFault

    p = cfg.pump
    if p is None:
        return True
    print(f"syringe pump ({p.kind} on {p.port or '?'}, address {p.address}):")
    try:
        pump = cfg.open_pump()
    except (DeviceFault, ValueError) as exc:
        print(f"  FAILED: {exc}")
        return False
    assert pump is not None
    try:
        status = pump.status()
        banner = getattr(getattr(pump, "identity", None), "banner", "?")
        state = "pumping" if status.running else "stopped"
        print(f"  ok: {banner}, syringe {p.syringe_diameter_mm:g} mm inside diameter, {state}")
        return status.ok
    finally:
        pump.close()


def _print_cameras() -> None:
    print("cameras:")
    for dev in sorted(glob.glob("/dev/video*")) or ["(no /dev/video* devices)"]:
        print(f"  opencv: {dev}")
    try:
        from hardware.cameras.spinnaker_camera import import_pyspin

        spin = import_pyspin()
        system = spin.System.GetInstance()
        cams = system.GetCameras()
        print(f"  spinnaker: {cams.GetSize()} FLIR camera(s)")
        cams.Clear()
        system.ReleaseInstance()
    except Exception as exc:  # the SDK is optional: say what is missing and go on
        print(f"  spinnaker: unavailable ({exc})")


def _check_camera(cfg: RigConfig) -> bool:
    from hardware.protocols import CameraTimeout, DeviceFault

    print(f"configured camera: {cfg.camera.kind} {cfg.camera.source!r}")
    try:
        cam = cfg.open_camera()
    except DeviceFault as exc:
        print(f"  FAILED: {exc}")
        return False
    try:
        first = cam.read(cfg.camera.timeout_s)
        second = cam.read(cfg.camera.timeout_s)
        h, w = first.image.shape[:2]
        rate = 1.0 / max(second.t_capture - first.t_capture, 1e-9)
        print(f"  ok: {w}×{h} px, ~{rate:.1f} frames/s, {cfg.optics.um_per_px} µm/px")
        return True
    except (CameraTimeout, DeviceFault) as exc:
        print(f"  FAILED: {exc}")
        return False
    finally:
        cam.close()


def _check_coils(coils: ArduinoCoils, watchdog: bool) -> None:
    from hardware.coils.events import EventKind
    from hardware.coils.wire import FaultCode
    from hardware.protocols import DeviceFault, FieldCommand

    ready = coils.ready
    assert ready is not None
    print(f"  handshake ok on {coils.port}: protocol v{ready.version}, {ready.coils} coils,")
    print(f"  watchdog {ready.watchdog_ms} ms, synthesis {ready.tick_hz} Hz")
    status = coils.status()
    print(f"  status: flags {status.flags!r}, crc errors {status.crc_errors}")
    if watchdog:
        coils.apply(FieldCommand(0.0, math.pi / 2, 1.0, 0.2))
        coils.suspend_heartbeat(3 * ready.watchdog_ms / 1000)
        time.sleep(2 * ready.watchdog_ms / 1000)
        fired = any(
            e.kind is EventKind.FIRMWARE_FAULT and e.fault is FaultCode.WATCHDOG
            for e in coils.events.history
        )
        print(f"  watchdog test: {'fired' if fired else 'DID NOT FIRE'}")
        coils.zero()
        if not fired:
            raise DeviceFault("firmware watchdog did not fire")


def _print_calibration(cfg: RigConfig) -> None:
    from hardware.magnetics.helmholtz import biot_savart_field

    rig = cfg.helmholtz()
    print("calibration (centre field per ampere):")
    for i, (pair, axis) in enumerate(zip(rig.pairs, rig.axes, strict=True)):
        numeric = biot_savart_field(pair, (0.0, 0.0, 0.0))[2]
        imax = rig.limits.max_current[i]
        print(
            f"  ch{i} {axis:>2} {pair.name:<6} N={pair.turns} R={pair.radius * 1e3:g} mm "
            f"H={pair.separation * 1e3:g} mm: {rig.mT_per_A[i]:.4f} mT/A "
            f"(formula {pair.center_mT_per_A:.4f}, numeric {numeric:.4f}), "
            f"{pair.resistance:.1f} Ω, ≤ {imax:g} A → {imax * rig.mT_per_A[i]:.2f} mT"
        )
    lim = rig.limits
    print(f"  limits: |B| ≤ {lim.max_field:g} mT, f ≤ {lim.max_frequency:g} Hz")


def run_field(args: argparse.Namespace) -> int:
    from hardware.magnetics.helmholtz import clamp_command
    from hardware.protocols import DeviceFault, FieldCommand

    if not (args.seconds > 0 and args.freq >= 0 and args.amplitude >= 0):
        raise UsageError("--seconds must be > 0, --freq and --amplitude ≥ 0")
    cfg = _config(args)
    wanted = FieldCommand(math.radians(args.alpha), math.radians(args.beta), args.freq,
                          args.amplitude)  # fmt: skip
    clamp = clamp_command(wanted, cfg.helmholtz())
    for reason in clamp.reasons:
        print(f"clamped: {reason}")
    try:
        coils = _open_coils(cfg)
    except DeviceFault as exc:
        print(f"coil controller: {exc}")
        return 1
    stop = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda *_: stop.set())
    try:
        coils.apply(clamp.command)
        _report(coils, args.seconds, stop)
    except DeviceFault as exc:
        print(f"fault: {exc}")
        return 1
    finally:
        _zero_and_close(coils)
        signal.signal(signal.SIGINT, previous)
    if stop.is_set():
        print("parkour: interrupted", file=sys.stderr)
        return 130
    return 0


def _report(coils: ArduinoCoils, seconds: float, stop: threading.Event) -> None:
    """Print the field twice a second until ``seconds`` pass or ``stop`` is set (Ctrl-C sets
    it from a signal handler, so no KeyboardInterrupt lands inside the driver's locks)."""
    end = time.monotonic() + seconds
    while not stop.is_set() and (left := end - time.monotonic()) > 0:
        s = coils.status()
        bx, by, bz = s.field
        print(f"B = ({bx:+.3f}, {by:+.3f}, {bz:+.3f}) mT  |B| = {math.hypot(bx, by, bz):.3f} mT")
        stop.wait(min(0.5, left))


def _zero_and_close(coils: ArduinoCoils) -> None:
    from hardware.protocols import DeviceFault

    try:
        coils.zero()
        print("coils at zero")
    except DeviceFault as exc:
        print(f"zero failed ({exc}); the firmware watchdog zeroes the coils within 200 ms")
    finally:
        coils.close()
