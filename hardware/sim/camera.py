"""``SimCamera``: the simulated microscope camera (implements :class:`hardware.protocols.Camera`).

Modes:

* ``"paced"`` — a background thread steps the shared world and renders one frame every
  Δ = ``world.dt`` seconds of wall-clock time (25 fps), like the real camera;
  ``t_capture`` is ``time.monotonic()``.
* ``"free"`` — the same thread without sleeping, for accelerated runs.
* ``"lockstep"`` — no thread: every ``read`` steps the world once and renders it, so a
  closed loop sees every frame and a run is reproducible bit for bit.

In ``free`` and ``lockstep`` modes ``t_capture`` is simulated time (frame × Δ), so velocity
estimates downstream stay physical when the loop runs faster than real time.
``read(timeout)`` returns the newest frame not yet returned, waiting up to ``timeout`` [s];
it raises :class:`CameraTimeout` when none arrives, or at once after :meth:`close`.

Settings (:data:`SIM_LIMITS`): exposure [ms] and gain [dB], modelled by the renderer's
:class:`~hardware.sim.render.Sensor` (brightness, noise, motion smear).  The frame rate is
the world's time step and has no setting; nor does auto-exposure (the dashboard's one-shot
auto works on any camera with an exposure).

The renderer's hard-camera perturbations (:mod:`hardware.sim.perturb`) drop and delay frames
here, through a :class:`~hardware.sim.transport.FrameLink`: a dropped frame's ``seq`` never
arrives, and a delayed frame keeps its capture time.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping
from dataclasses import replace
from typing import Literal

from hardware.camera_settings import check_change
from hardware.protocols import CameraSettings, CameraTimeout, Frame, SettingName, SettingRange
from hardware.sim.render import Renderer, Sensor
from hardware.sim.transport import FrameLink
from hardware.sim.world import World

__all__ = ["CameraMode", "SimCamera"]

CameraMode = Literal["paced", "free", "lockstep"]


SIM_LIMITS: dict[SettingName, SettingRange] = {
    "exposure_ms": SettingRange(0.05, 40.0),
    "gain_db": SettingRange(0.0, 24.0),
}


class SimCamera:
    """Renders the shared :class:`World`; see the module docstring for the three modes."""

    def __init__(self, world: World, renderer: Renderer, mode: CameraMode = "paced") -> None:
        if mode not in ("paced", "free", "lockstep"):
            raise ValueError(f"unknown camera mode {mode!r}")
        self.world, self.renderer, self.mode = world, renderer, mode
        self._cond = threading.Condition()
        self._latest: Frame | None = None
        self._returned = -1
        self._closed = False
        self._seq = 0
        self._sensor = Sensor(period_ms=world.dt * 1e3)
        self._link: FrameLink[Frame] = FrameLink(renderer.config.perturb)
        self._thread: threading.Thread | None = None
        if mode != "lockstep":
            self._thread = threading.Thread(target=self._run, name="sim-camera", daemon=True)
            self._thread.start()

    def read(self, timeout: float) -> Frame:
        if self.mode == "lockstep":
            with self._cond:
                if self._closed:
                    raise CameraTimeout("camera closed")
                while (frame := self._capture(simulated_clock=True)) is None:
                    pass  # dropped or still delayed: the next period's frame
                return frame
        deadline = time.monotonic() + timeout
        with self._cond:
            while not self._closed:
                if self._latest is not None and self._latest.seq > self._returned:
                    self._returned = self._latest.seq
                    return self._latest
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not self._cond.wait(remaining):
                    break
        raise CameraTimeout("camera closed" if self._closed else f"no frame within {timeout} s")

    def limits(self) -> Mapping[SettingName, SettingRange]:
        return SIM_LIMITS

    def settings(self) -> CameraSettings:
        sensor = self._sensor
        return CameraSettings(exposure_ms=sensor.exposure_ms, gain_db=sensor.gain_db)

    def configure(self, change: CameraSettings) -> CameraSettings:
        """From the next rendered frame on (one assignment: the render thread reads it once
        per frame)."""
        check_change(change, SIM_LIMITS, "the sim camera")
        sensor = self._sensor
        self._sensor = replace(
            sensor,
            exposure_ms=sensor.exposure_ms if change.exposure_ms is None else change.exposure_ms,
            gain_db=sensor.gain_db if change.gain_db is None else change.gain_db,
        )
        return self.settings()

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)

    def _capture(self, simulated_clock: bool) -> Frame | None:
        """Step and render one frame; the frame the link delivers now, if any."""
        snap = self.world.step()
        t = snap.t if simulated_clock else time.monotonic()
        frame = Frame(self.renderer.render(snap, self._sensor), t, self._seq)
        self._seq += 1
        return self._link.push(frame.seq, frame)

    def _run(self) -> None:
        period = self.world.dt
        next_t = time.monotonic()
        while True:
            with self._cond:
                if self._closed:
                    return
            frame = self._capture(simulated_clock=self.mode == "free")
            if frame is not None:
                with self._cond:
                    self._latest = frame
                    self._cond.notify_all()
            if self.mode == "paced":
                next_t += period
                delay = next_t - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                else:
                    next_t = time.monotonic()  # fell behind: drop, do not burst
            else:
                time.sleep(0)  # yield the GIL to readers
