"""The operator's state across restarts: ``<data_dir>/operator_state.json``.

What survives a restart of ``parkour serve``: the targets and waypoints [px], each obstacle's
inflation δ [px] (with the obstacle's centre [px] when last seen, since a new tracker gives
new track ids), the robot selection as its last known position [px], the loop parameters
(``PUT /api/params``), the camera's settings (``PUT /api/camera``), the segmentation
(``PUT /api/segmentation``, kept with the rig it was tuned on and that rig's own settings: it
is restored only on that rig while its own stay the same), and a latched E-stop (it
is latched again before the loop starts: only someone in control clears it, never a restart;
a latch younger than the saver's poll period when the process is killed is not on file).
The lease does not: a restarted service starts with it free, so control never passes to a
tab that may be gone.  No run is resumed either: the run
active at shutdown ended ``abort: shutdown`` (or, after a crash, ``fail: interrupted``).

:class:`StateSaver` writes the file on a thread of its own, never the control loop's and
never on the E-stop path: it polls the runner's status snapshot, writes when something
changed (robot-only moves at most every ``robot_every_s``) and writes once more on close.
Each write is atomic (a temporary file, ``fsync``, then ``os.replace``).  A write that fails
(a full disk, a read-only directory) is logged and reported once per change through
``on_health``; the state in memory stays right and the saver keeps trying.

:func:`load_state` reads the file back through the REST input models
(:mod:`backend.service.schemas`): non-finite or out-of-range values are refused as at the
REST boundary.  A file that is unreadable, truncated, too large or invalid is renamed aside
(``operator_state.json.<UTC time>.corrupt``), never deleted, and the service starts empty.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Literal

from pydantic import Field, ValidationError

from backend.loop.contract import LoopParams, SpeedModel
from backend.loop.status import RunnerStatus
from backend.service.schemas import (
    INT64_MAX,
    CameraIn,
    InflationIn,
    ParamsIn,
    PointIn,
    Strict,
    Text,
)
from backend.telemetry import Point
from backend.vision.tuning import SegmentationSettings
from hardware.protocols import CameraSettings

log = logging.getLogger(__name__)
#: A larger file is refused unread [bytes] (a full state is a few kB).
MAX_FILE_BYTES = 1 << 20
#: The most targets, waypoints or inflations kept (``POST`` may add beyond ``PUT``'s 256).
MAX_ITEMS = 10_000
HealthHandler = Callable[[bool, str | None], None]  # (saved ok, why not)


class SavedInflation(InflationIn):
    """One obstacle's δ [px]: its track id and its centre [px] when last seen."""

    obstacle: int = Field(ge=0, le=INT64_MAX, description="the track id when saved")
    at: PointIn | None = Field(default=None, description="its centre when last seen [px]")


class SavedScale(Strict):
    """The operator's image scale, and the rig's that it replaced: it is restored only while
    the rig's own (its config's ``[optics] um_per_px``) is still that one."""

    um_per_px: float = Field(gt=0.0, le=10_000.0, description="[µm/px]")
    rig_um_per_px: float = Field(gt=0.0, le=10_000.0, description="[µm/px]")
    objective: str | None = Field(
        default=None, max_length=40, description="the objective preset that set it"
    )


class SavedSpeedModel(Strict):
    """The accepted speed model (paper Fig. 8D) and the rig it was fitted on: restored only
    on that rig."""

    kappa: float = Field(gt=0.0, le=100.0, description="slope κ [-]")
    step_out_hz: float = Field(gt=0.0, le=10_000.0, description="step-out f_so [Hz]")
    radius_um: float = Field(gt=0.0, le=10_000.0, description="bead radius R [µm]")
    fitted_at: float = Field(default=0.0, ge=0.0, description="[epoch s]")
    rig: str = Field(max_length=500, description="the rig's name when it was fitted")

    def model(self) -> SpeedModel:
        return SpeedModel(self.kappa, self.step_out_hz, self.radius_um, self.fitted_at)


class SavedSegmentation(Strict):
    """The operator's segmentation, the rig it was tuned on (its name) and that rig's own
    settings then: it is restored only on the same rig while the rig's own are unchanged."""

    settings: SegmentationSettings
    rig: Text = Field(max_length=1000, description="the rig's name (sim, real:<config>)")
    rig_settings: SegmentationSettings = Field(description="the rig's own, when saved")


class OperatorState(Strict):
    """The file's content, version ``v``; every value is bounded as at the REST boundary."""

    v: Literal[1] = 1
    saved_at: float = Field(default=0.0, ge=0.0, description="[epoch s]")
    targets: list[PointIn] = Field(default_factory=list, max_length=MAX_ITEMS)
    waypoints: list[PointIn] = Field(default_factory=list, max_length=MAX_ITEMS)
    inflation: list[SavedInflation] = Field(default_factory=list, max_length=MAX_ITEMS)
    robot: PointIn | None = Field(default=None, description="last known position [px]")
    params: ParamsIn = Field(default_factory=lambda: ParamsIn.model_validate({}))
    estop: bool = Field(default=False, description="the E-stop was latched: it stays latched")
    camera: CameraIn | None = Field(default=None, description="the camera's settings")
    scale: SavedScale | None = Field(default=None, description="the operator's µm/px")
    segmentation: SavedSegmentation | None = Field(
        default=None, description="the operator's segmentation (when not the rig's own)"
    )
    speed_model: SavedSpeedModel | None = Field(default=None, description="the accepted fit")

    def loop_params(self, base: LoopParams) -> LoopParams:
        """``base`` with the saved loop parameters (as ``PUT /api/params`` applies them)."""
        changes = self.params.model_dump(exclude_none=True)
        changes.pop("lost_robot_frames", None)
        return replace(base, **changes)


def snapshot(
    status: RunnerStatus,
    seen: dict[int, Point],
    camera: CameraSettings | None = None,
    rig_um_per_px: float | None = None,
    segmentation: SavedSegmentation | None = None,
    rig_name: str = "",
) -> OperatorState:
    """The operator's part of ``status``; ``seen`` maps obstacle ids to their centres [px]
    (the latest frame's, else the last saved).  A δ of 0 (removed) is not kept; nor are camera
    settings outside what ``PUT /api/camera`` accepts."""
    params = ParamsIn.model_validate(
        {
            **status.to_dict()["params"],
            "lost_robot_frames": status.lost_robot_frames,
        }
    )
    inflation = [
        SavedInflation(obstacle=i, delta=d, at=_on_image(seen.get(i)))
        for i, d in status.inflation
        if d > 0.0
    ]
    return OperatorState(
        saved_at=time.time(),
        targets=[PointIn(x=x, y=y) for x, y in status.targets],
        waypoints=[PointIn(x=x, y=y) for x, y in status.waypoints],
        inflation=inflation,
        robot=_on_image(status.robot),
        params=params,
        estop=status.estop,
        camera=_camera_in(camera),
        scale=_scale(status.um_per_px, rig_um_per_px, status.objective),
        segmentation=segmentation,
        speed_model=_speed_model(status.speed_model, rig_name),
    )


def _speed_model(model: SpeedModel | None, rig: str) -> SavedSpeedModel | None:
    if model is None:
        return None
    try:
        return SavedSpeedModel(**asdict(model), rig=rig)
    except ValidationError:
        return None


def _scale(
    um_per_px: float | None, rig: float | None, objective: str | None = None
) -> SavedScale | None:
    """The operator's scale, when it is not the rig's own (or an objective set it)."""
    if um_per_px is None or rig is None or (um_per_px == rig and objective is None):
        return None
    try:
        return SavedScale(um_per_px=um_per_px, rig_um_per_px=rig, objective=objective)
    except ValidationError:
        return None


def _camera_in(camera: CameraSettings | None) -> CameraIn | None:
    if camera is None or not camera.given():
        return None
    try:
        return CameraIn.model_validate(camera.given())
    except ValidationError:
        return None


def _on_image(p: Point | None) -> PointIn | None:
    """A tracked position, or None when there is none or it lies off the image (a filter
    coasting past the edge, a cell half out of view)."""
    if p is None:
        return None
    try:
        return PointIn(x=p[0], y=p[1])
    except ValidationError:
        return None


def dump_state(state: OperatorState) -> bytes:
    """The file's bytes: indented JSON, readable and editable by hand."""
    return json.dumps(state.model_dump(mode="json"), indent=1).encode()


@dataclass(frozen=True, slots=True)
class Loaded:
    """What :func:`load_state` found: the state (None: none or refused), why it was refused,
    and where the refused file was put aside."""

    state: OperatorState | None
    problem: str | None = None
    kept_as: Path | None = None


def load_state(path: Path) -> Loaded:
    """Read and validate the saved state; a bad file is renamed aside, never deleted."""
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        return Loaded(None)
    except OSError as exc:
        return Loaded(None, f"cannot read {path.name}: {exc}")
    try:
        if size > MAX_FILE_BYTES:
            raise ValueError(f"{size} bytes, over the {MAX_FILE_BYTES} byte limit")
        return Loaded(OperatorState.model_validate_json(path.read_bytes()))
    except OSError as exc:
        return Loaded(None, f"cannot read {path.name}: {exc}")
    except (ValueError, ValidationError) as exc:  # ValidationError: bad JSON or a bad value
        return Loaded(None, f"{path.name} is invalid: {_why(exc)}", _put_aside(path))


def _why(exc: Exception) -> str:
    if isinstance(exc, ValidationError):
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "file"
        more = f" (and {exc.error_count() - 1} more)" if exc.error_count() > 1 else ""
        return f"{where}: {first['msg']}{more}"
    return str(exc)


def _put_aside(path: Path) -> Path | None:
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    aside = path.with_name(f"{path.name}.{stamp}.corrupt")
    try:
        os.replace(path, aside)
    except OSError as exc:
        log.warning("could not put the bad %s aside as %s: %s", path, aside.name, exc)
        return None
    return aside


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` whole or not at all (temp file, fsync, rename)."""
    tmp = path.with_name(f"{path.name}.tmp")
    try:
        with open(tmp, "wb") as out:
            out.write(data)
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, path)
    except OSError:
        with contextlib.suppress(OSError):
            if tmp.is_file():
                tmp.unlink()
        raise
    with contextlib.suppress(OSError):  # the rename survives a power cut once the dir is synced
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _same_but_robot(a: OperatorState, b: OperatorState) -> bool:
    skip = {"saved_at", "robot"}
    return a.model_dump(exclude=skip) == b.model_dump(exclude=skip)


class StateSaver:
    """Polls ``status()`` every ``period_s`` on its own thread and saves what changed."""

    def __init__(
        self,
        path: Path,
        status: Callable[[], RunnerStatus],
        obstacles: Callable[[], dict[int, Point]],
        on_health: HealthHandler,
        period_s: float = 0.5,
        robot_every_s: float = 5.0,
        camera: Callable[[], CameraSettings] | None = None,
        rig_um_per_px: float | None = None,
        segmentation: Callable[[], SavedSegmentation | None] | None = None,
        rig_name: str = "",
    ) -> None:
        self.path = path
        self.segmentation = segmentation
        self.rig_name = rig_name
        self.status, self.obstacles, self.on_health = status, obstacles, on_health
        self.camera, self.rig_um_per_px = camera, rig_um_per_px
        self.period_s, self.robot_every_s = period_s, robot_every_s
        self.ok: bool = True  # the last write succeeded (or none was needed yet)
        self.error: str | None = None  # why not, while ``ok`` is False
        self._failing = False  # a pass raised: logged once until one succeeds
        self.saved: OperatorState | None = None  # what the file holds, as last written
        self._saved_at = 0.0  # monotonic [s] of the last write
        self._seen: dict[int, Point] = {}
        self._lock = threading.Lock()  # one save at a time (the thread, or close)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._work, name="operator-state", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def close(self) -> None:
        """Stop the thread and save the final state (when it ever started)."""
        started = self._thread.is_alive()
        self._stop.set()
        if started:
            self._thread.join(timeout=10)
            try:
                self.save(force=True)
            except Exception:  # shutdown goes on: the last periodic save is on disk
                log.exception("the final save of the operator state failed")

    def _work(self) -> None:
        while not self._stop.wait(self.period_s):
            try:
                self.save()
                self._failing = False
            except Exception as exc:  # a defect: the saver outlives it, and says so once
                if not self._failing:
                    log.exception("saving the operator state failed")
                    self._health(False, f"{type(exc).__name__}: {exc}")
                self._failing = True

    def save(self, force: bool = False) -> bool:
        """Write the current state if it changed (``force``: robot moves too); True if
        written or unchanged, False if the write failed."""
        with self._lock:
            status = self.status()
            inflated = {i for i, _ in status.inflation}
            seen = {i: c for i, c in (self._seen | self.obstacles()).items() if i in inflated}
            self._seen = seen  # the inflated obstacles' last centres, and no others
            camera = None if self.camera is None else self.camera()
            tuned = None if self.segmentation is None else self.segmentation()
            state = snapshot(status, seen, camera, self.rig_um_per_px, tuned, self.rig_name)
            if state.robot is None and status.robot is not None and self.saved is not None:
                state = state.model_copy(update={"robot": self.saved.robot})  # last on image
            if not self._due(state, force):
                return True
            try:
                write_atomic(self.path, dump_state(state))
            except OSError as exc:
                self._health(False, f"cannot write {self.path}: {exc}")
                return False
            self.saved, self._saved_at = state, time.monotonic()
            self._health(True, None)
            return True

    def _due(self, state: OperatorState, force: bool) -> bool:
        last = self.saved
        if last is None or not _same_but_robot(state, last):
            return True
        if state.robot == last.robot:
            return False
        return force or time.monotonic() - self._saved_at >= self.robot_every_s

    def _health(self, ok: bool, error: str | None) -> None:
        if ok == self.ok:
            self.error = error if not ok else None
            return
        self.ok, self.error = ok, error
        if not ok:
            log.warning("operator state not saved (kept in memory, retried): %s", error)
        try:
            self.on_health(ok, error)
        except Exception:
            log.exception("reporting the operator state's health failed")
