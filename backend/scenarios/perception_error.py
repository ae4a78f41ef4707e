"""Perception error of ``parkour sim --mode pipeline`` against the simulator's truth, and the
cause of every collision (issue #14 item 2: why pipeline mode collides more than oracle mode).

Per processed frame, :class:`PerceptionProbe` matches the obstacles the navigator saw (the
pipeline's round blobs; discretised walls are left out) one to one to the true disks, within
½·r of a centre (r for a disk cut by the border; :func:`backend.scenarios.detection.match`),
and records for every match:

* the centre error |ĉ − c| [px] and the velocity error |v̂ − v| [px/frame], the latter split
  into *steady* (no change of the true velocity, a bounce, in the last ``SETTLE_WINDOW``
  frames) and *after a change*;
* the zone radii against the oracle's (:mod:`backend.scenarios.oracle`): the safety radius
  r̂_i the navigator used minus r + R + δ (δ = v_m + v_c,max, the paper's one-frame buffer), the
  contact radius (the collision veto's) minus r + R, and r̂_i − δ − (r + R), the contact
  radius the DQN's one-frame filter assumes (it subtracts δ from the safety radius);
* whether a moving disk was reported at rest (v̂ = 0: a new track or a restarted fit; the
  collision veto takes a zero velocity for a static obstacle and checks it one frame ahead).

*Latency* [frames], two ways: after each change of a disk's true velocity by more than
``CHANGE`` px/frame, the frames until its estimate is within ``CHANGE`` of the new velocity
(*settle*); and the lag k that minimises the mean |v̂(t) − v(t − k)| over every match (pooled
over the run, and per track for tracks that saw a change).  Missed and false detections come
from :mod:`backend.scenarios.detection` (recall and precision of the same frames).

A *collision* (the world's count grows) is traced to the disk it hit (the nearest after the
step; a rectangle's is only named ``rectangle``, the probe matches disks) and to the decision
that drove into it, the last frame the loop acted on
(:class:`CollisionCause`): was that disk detected, its track's age, its estimated against its
true position and velocity, and the veto's constant-velocity forecast
(:func:`planners.navigation.veto.forecast_clearance`) of the commanded step against it on
the estimate and on the truth.  The frames before the contact at which each forecast first
went below the veto's margin say how late the estimate warned.  :class:`Cause` names the
error that hid the collision: the truth forecast it but the estimate did not, and replacing
the estimate's velocity (or position and radius, or the robot's position) by the truth's makes
it forecast the collision too.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from backend.scenarios.detection import match
from backend.vision.types import Perception
from hardware.sim.world import WorldSnapshot
from planners.navigation.types import NavObservation
from planners.navigation.veto import forecast_clearance

__all__ = [
    "Cause",
    "CollisionCause",
    "PerceptionErrorSummary",
    "PerceptionErrorTally",
    "PerceptionProbe",
    "Spread",
]

#: A change of a disk's true velocity that counts as a bounce [px/frame]; also the tolerance
#: within which its estimate has *settled* on the new velocity.
CHANGE = 1.0
#: Frames after a change of the true velocity during which a velocity error counts as
#: *after a change*; also the longest settle time looked for (the tracker's 15-frame window).
SETTLE_WINDOW = 15
#: Lags k [frames] tried when aligning v̂(t) with v(t − k).
MAX_LAG = 15
#: Decisions kept to trace a collision [frames]; the veto's forecast horizon.
HISTORY = 10
#: Disks up to this radius [px] are the "25 px obstacle" of the zone-radius check.
SMALL = 30.0
#: The veto's margin [px] (:func:`planners.navigation.veto.veto`).
MARGIN = 2.0
#: A disk this close to the robot [px of gap] is *near* it: the robot's disk, erased from
#: the obstacle mask, may cut it.
NEAR = 10.0


class Cause(StrEnum):
    """Why the loop drove into (or stayed in the way of) the disk it hit."""

    MISSED = "missed"  # the disk was not detected in the frame the loop acted on
    VELOCITY = "velocity"  # the estimate's velocity hid the collision the truth forecast
    POSITION = "position"  # its centre or radius hid it
    ROBOT = "robot"  # the robot's estimated position hid it
    COMBINED = "combined"  # no single error: only the whole estimate hid it
    FORESEEN = "foreseen"  # the estimate forecast it too (no safe heading, or the veto is off)
    UNFORESEEN = "unforeseen"  # the truth's forecast did not see it either (a future bounce)
    WALL = "wall"  # a vessel wall, not a disk
    RECTANGLE = "rectangle"  # a rectangle (Fig. S9B): the probe traces disks only


@dataclass(frozen=True, slots=True)
class Spread:
    """p50 / p95 / max of one error over every sample (None without a sample)."""

    p50: float | None
    p95: float | None
    max: float | None
    n: int

    @classmethod
    def of(cls, values: NDArray[np.float64]) -> Spread:
        v = values[np.isfinite(values)]
        if len(v) == 0:
            return cls(None, None, None, 0)
        p50, p95 = np.percentile(v, [50, 95])
        return cls(round(float(p50), 3), round(float(p95), 3), round(float(v.max()), 3), len(v))


@dataclass(frozen=True, slots=True)
class CollisionCause:
    """One collision traced back (see the module docstring); errors [px], [px/frame].

    ``frame`` is the world frame after the contact began; ``obstacle`` the index of the true
    disk (−1 for a wall); ``held`` the robot was stopped (field off) by the decision;
    ``warned_est`` / ``warned_true`` how many frames before the contact the estimate / the
    truth first forecast it for the commanded step (None: never within ``HISTORY``);
    ``in_blob`` a missed disk's centre lay inside another detection's box (merged with a
    neighbour into one blob)."""

    seed: int
    frame: int
    obstacle: int
    cause: Cause
    detected: bool
    mode: str
    held: bool
    vetoed: bool
    track_age: int | None = None
    position_error: float | None = None
    velocity_error: float | None = None
    true_speed: float | None = None
    reported_static: bool = False
    since_change: int | None = None
    robot_error: float | None = None
    warned_est: int | None = None
    warned_true: int | None = None
    in_blob: bool = False


@dataclass(frozen=True, slots=True)
class PerceptionErrorSummary:
    """Pooled perception figures of one or many runs (see the module docstring)."""

    frames: int
    matches: int
    position_error: Spread  # [px]
    velocity_error: Spread  # [px/frame]
    velocity_error_steady: Spread
    velocity_error_after_change: Spread
    velocity_lag: int | None  # [frames], pooled arg min_k mean |v̂(t) − v(t − k)|
    track_lag: Spread  # the same per track (tracks that saw a change) [frames]
    settle: Spread  # frames from a change of the true velocity to a settled estimate
    unsettled: int  # changes not settled within SETTLE_WINDOW frames
    reported_static_rate: float  # moving disks reported with v̂ = 0, of their matches
    safety_error: Spread  # r̂_i − (r + R + δ) [px]
    safety_error_small: Spread  # the same for disks of r ≤ SMALL
    contact_error: Spread  # contact − (r + R) [px]
    contact_error_near: Spread  # the same for disks within NEAR of the robot
    filter_contact_error_small: Spread  # r̂_i − δ − (r + R), r ≤ SMALL [px]
    robot_error: Spread  # [px], against the world the loop acts on
    collisions: tuple[CollisionCause, ...]
    causes: dict[str, int]


@dataclass(slots=True)
class PerceptionErrorTally:
    """Raw samples of one or many runs; :meth:`summary` pools them."""

    frames: int = 0
    position: list[NDArray[np.float64]] = field(default_factory=list)
    velocity: list[NDArray[np.float64]] = field(default_factory=list)
    since_change: list[NDArray[np.float64]] = field(default_factory=list)
    moving: list[NDArray[np.bool_]] = field(default_factory=list)
    at_rest: list[NDArray[np.bool_]] = field(default_factory=list)
    safety: list[NDArray[np.float64]] = field(default_factory=list)
    contact: list[NDArray[np.float64]] = field(default_factory=list)
    near: list[NDArray[np.bool_]] = field(default_factory=list)
    filter_contact: list[NDArray[np.float64]] = field(default_factory=list)
    small: list[NDArray[np.bool_]] = field(default_factory=list)
    robot: list[float] = field(default_factory=list)
    settle: list[int] = field(default_factory=list)
    unsettled: int = 0
    lag_sum: NDArray[np.float64] = field(default_factory=lambda: np.zeros(MAX_LAG + 1))
    lag_count: NDArray[np.float64] = field(default_factory=lambda: np.zeros(MAX_LAG + 1))
    track_lag: list[int] = field(default_factory=list)
    collisions: list[CollisionCause] = field(default_factory=list)

    @classmethod
    def pooled(cls, tallies: list[PerceptionErrorTally]) -> PerceptionErrorTally:
        out = cls()
        for t in tallies:
            out.frames += t.frames
            for name in ("position", "velocity", "since_change", "moving", "at_rest", "safety",
                         "contact", "near", "filter_contact", "small", "robot", "settle",
                         "track_lag", "collisions"):  # fmt: skip
                getattr(out, name).extend(getattr(t, name))
            out.unsettled += t.unsettled
            out.lag_sum += t.lag_sum
            out.lag_count += t.lag_count
        return out

    def summary(self) -> PerceptionErrorSummary:
        def cat(parts: list[NDArray[np.float64]]) -> NDArray[np.float64]:
            return np.concatenate(parts) if parts else np.zeros(0)

        def flags(parts: list[NDArray[np.bool_]]) -> NDArray[np.bool_]:
            return np.concatenate(parts) if parts else np.zeros(0, bool)

        vel, since = cat(self.velocity), cat(self.since_change)
        moving, rest, small = flags(self.moving), flags(self.at_rest), flags(self.small)
        safety = cat(self.safety)
        mean_lag = np.divide(self.lag_sum, self.lag_count, where=self.lag_count > 0,
                             out=np.full(MAX_LAG + 1, np.inf))  # fmt: skip
        causes: dict[str, int] = {}
        for c in self.collisions:
            causes[str(c.cause)] = causes.get(str(c.cause), 0) + 1
        return PerceptionErrorSummary(
            frames=self.frames,
            matches=len(vel),
            position_error=Spread.of(cat(self.position)),
            velocity_error=Spread.of(vel),
            velocity_error_steady=Spread.of(vel[since >= SETTLE_WINDOW]),
            velocity_error_after_change=Spread.of(vel[since < SETTLE_WINDOW]),
            velocity_lag=int(np.argmin(mean_lag)) if np.isfinite(mean_lag).any() else None,
            track_lag=Spread.of(np.asarray(self.track_lag, np.float64)),
            settle=Spread.of(np.asarray(self.settle, np.float64)),
            unsettled=self.unsettled,
            reported_static_rate=float(rest[moving].mean()) if moving.any() else 0.0,
            safety_error=Spread.of(safety),
            safety_error_small=Spread.of(safety[small]),
            contact_error=Spread.of(cat(self.contact)),
            contact_error_near=Spread.of(cat(self.contact)[flags(self.near)]),
            filter_contact_error_small=Spread.of(cat(self.filter_contact)[small]),
            robot_error=Spread.of(np.asarray(self.robot, np.float64)),
            collisions=tuple(self.collisions),
            causes=causes,
        )


@dataclass(frozen=True, slots=True)
class _Decision:
    """What one processed frame decided, with the truth beside it (a collision's trace)."""

    now: WorldSnapshot  # the world the loop acted on
    obs: NavObservation | None  # the navigator's input (None: no tracked robot)
    heading: float | None  # the commanded rolling direction [rad], None: field off
    mode: str
    vetoed: bool
    det_of: dict[int, int]  # true disk index → index into obs.centers
    track_of: dict[int, int]  # true disk index → track id
    boxes: NDArray[np.float64]  # (M, 4) x, y, w, h of every detection [px]


class PerceptionProbe:
    """Collects one pipeline run's :class:`PerceptionErrorTally`; call :meth:`frame` for every
    processed frame and :meth:`world` with every world snapshot."""

    def __init__(self, seed: int, scale: float = 1.0, horizon: int = HISTORY) -> None:
        self.seed = seed
        self.scale = scale
        self.horizon = horizon
        self.tally = PerceptionErrorTally()
        self._history: deque[_Decision] = deque(maxlen=HISTORY)
        self._collisions: int | None = None
        self._wall: int | None = None
        self._born: dict[int, int] = {}  # track id → frame first seen
        self._last_v: NDArray[np.float64] | None = None
        self._changed: NDArray[np.float64] | None = None  # frame of each disk's last change
        self._pending: dict[int, int] = {}  # disk → frame of an unsettled change
        self._v_true: list[NDArray[np.float64]] = []  # per frame (N, 2)
        self._v_est: list[NDArray[np.float64]] = []  # per frame (N, 2), NaN unmatched
        self._ever_changed: set[int] = set()

    # -- per frame ------------------------------------------------------------------------

    def world(self, snap: WorldSnapshot) -> None:
        """A new world snapshot (before the loop acts on it): trace a new collision."""
        first = self._collisions is None
        hit = not first and snap.collisions > (self._collisions or 0)
        wall = not first and snap.wall_collisions > (self._wall or 0)
        self._collisions, self._wall = snap.collisions, snap.wall_collisions
        self._track_changes(snap)
        if (hit or wall) and self._history:
            self.tally.collisions.append(self._trace(snap, wall and not hit))

    def frame(
        self,
        perc: Perception,
        obs: NavObservation | None,
        heading: float | None,
        mode: str,
        vetoed: bool,
        seen: WorldSnapshot,
        now: WorldSnapshot,
    ) -> None:
        """One processed frame: the perception of ``seen``, the navigator's input ``obs``,
        its command (``heading`` None: field off), acted on while the world is at ``now``.
        Errors are the perception's (against ``seen``); latency is against ``now``."""
        t = self.tally
        t.frames += 1
        s = self.scale
        n_true = len(seen.obstacle_pos)
        which, rows_in_obs, det = _blobs(perc)
        for ob in perc.obstacles:
            self._born.setdefault(ob.id, int(seen.frame))
        m = match(det, s * seen.obstacle_pos, s * seen.obstacle_radius,
                  (s * seen.size[0], s * seen.size[1]))  # fmt: skip
        det_of = {c: rows_in_obs[r] for r, c in zip(m.rows.tolist(), m.cols.tolist(), strict=True)}
        track_of = {c: perc.obstacles[which[r]].id
                    for r, c in zip(m.rows.tolist(), m.cols.tolist(), strict=True)}  # fmt: skip
        v_est = np.full((n_true, 2), np.nan)
        if obs is not None and len(m.rows):
            cols = m.cols
            idx = np.array([det_of[c] for c in cols.tolist()], np.int64)
            v_hat = obs.velocities[idx] / s
            v_est[cols] = v_hat
            r_true = seen.obstacle_radius[cols]
            true_contact = r_true + seen.robot_radius
            delta = _buffer(seen, obs.robot_speed / s)
            safety = obs.radii[idx] / s
            t.position.append(np.hypot(*(obs.centers[idx] / s - seen.obstacle_pos[cols]).T))
            t.velocity.append(np.hypot(*(v_hat - seen.obstacle_vel[cols]).T))
            t.since_change.append(float(now.frame) - self._changed_at(cols))
            t.moving.append(~seen.obstacle_static[cols])
            t.at_rest.append(~np.any(obs.velocities[idx] != 0.0, axis=1))
            t.safety.append(safety - (true_contact + delta))
            t.contact.append(obs.contact_radii[idx] / s - true_contact)
            gap = np.hypot(*(seen.obstacle_pos[cols] - seen.robot_pos).T) - true_contact
            t.near.append(gap < NEAR)
            t.filter_contact.append(safety - delta - true_contact)
            t.small.append(r_true <= SMALL)
            self._settle(cols, v_hat, now.obstacle_vel[cols], int(now.frame))
        if obs is not None:
            t.robot.append(float(np.hypot(*(obs.robot / s - now.robot_pos))))
        self._v_true.append(now.obstacle_vel.copy())
        self._v_est.append(v_est)
        boxes = np.array([ob.bbox for ob in perc.obstacles], np.float64).reshape(-1, 4)
        self._history.append(_Decision(now, obs, heading, mode, vetoed, det_of, track_of, boxes))

    def finish(self, snap: WorldSnapshot) -> PerceptionErrorTally:
        """The run's tally, after its last world snapshot ``snap``."""
        self.world(snap)
        self._lags()
        return self.tally

    # -- helpers --------------------------------------------------------------------------

    def _track_changes(self, snap: WorldSnapshot) -> None:
        """Note every disk whose true velocity changed by more than CHANGE this frame."""
        v = snap.obstacle_vel
        if self._last_v is None or self._last_v.shape != v.shape:
            self._last_v = v.copy()
            self._changed = np.full(len(v), -np.inf)
            return
        assert self._changed is not None
        changed = np.flatnonzero(np.hypot(*(v - self._last_v).T) > CHANGE)
        for j in changed.tolist():
            if j in self._pending:
                self.tally.unsettled += 1  # changed again before it settled
            self._pending[j] = int(snap.frame)
            self._ever_changed.add(j)
        self._changed[changed] = float(snap.frame)
        self._last_v = v.copy()

    def _settle(
        self,
        cols: NDArray[np.int64],
        v_hat: NDArray[np.float64],
        v_true: NDArray[np.float64],
        frame: int,
    ) -> None:
        ok = np.hypot(*(v_hat - v_true).T) <= CHANGE
        for j, good in zip(cols.tolist(), ok.tolist(), strict=True):
            since = self._pending.get(j)
            if since is None:
                continue
            if good:
                self.tally.settle.append(frame - since)
                del self._pending[j]
            elif frame - since > SETTLE_WINDOW:
                self.tally.unsettled += 1
                del self._pending[j]

    def _lags(self) -> None:
        """Fold this run's velocity histories into the lag sums (pooled and per track)."""
        if not self._v_true:
            return
        try:
            vt, ve = np.stack(self._v_true), np.stack(self._v_est)  # (F, N, 2)
        except ValueError:  # the number of disks changed: no aligned history
            return
        per_track = np.full((MAX_LAG + 1, vt.shape[1]), np.nan)
        for k in range(min(MAX_LAG, len(vt) - 1) + 1):
            err = np.hypot(*(ve[k:] - vt[: len(vt) - k]).transpose(2, 0, 1))  # (F − k, N)
            ok = np.isfinite(err)
            self.tally.lag_sum[k] += float(err[ok].sum())
            self.tally.lag_count[k] += float(ok.sum())
            n = ok.sum(axis=0)
            total = np.where(ok, err, 0.0).sum(axis=0)
            per_track[k] = np.divide(total, n, out=np.full(len(n), np.nan), where=n > 0)
        counts = np.isfinite(ve[:, :, 0]).sum(axis=0)
        for j in sorted(self._ever_changed):
            col = per_track[:, j]
            if counts[j] >= 2 * MAX_LAG and np.isfinite(col).all():
                self.tally.track_lag.append(int(np.argmin(col)))

    def _trace(self, snap: WorldSnapshot, wall: bool) -> CollisionCause:
        """The collision that began in the step before ``snap``, traced to its decision."""
        d = self._history[-1]
        held = d.heading is None
        frame = int(snap.frame)
        if not wall and snap.rects.n:
            return CollisionCause(self.seed, frame, -1, Cause.RECTANGLE, False, d.mode, held,
                                  d.vetoed)  # fmt: skip
        if wall or len(snap.obstacle_pos) == 0:
            return CollisionCause(self.seed, frame, -1, Cause.WALL, False, d.mode, held, d.vetoed)
        gap = np.hypot(*(snap.obstacle_pos - snap.robot_pos).T) - snap.obstacle_radius
        j = int(np.argmin(gap))
        warned_est, warned_true = self._warnings(j)
        obs, i = d.obs, d.det_of.get(j)
        if obs is None or i is None:
            c = self.scale * d.now.obstacle_pos[j]
            b = d.boxes
            inside = (b[:, 0] <= c[0]) & (c[0] <= b[:, 0] + b[:, 2])
            inside &= (b[:, 1] <= c[1]) & (c[1] <= b[:, 1] + b[:, 3])
            return CollisionCause(self.seed, frame, j, Cause.MISSED, False, d.mode, held,
                                  d.vetoed, warned_est=warned_est, warned_true=warned_true,
                                  in_blob=bool(inside.any()))  # fmt: skip
        s, now = self.scale, d.now
        v_hat = obs.velocities[i] / s
        since = float(now.frame) - float(self._changed_at(np.array([j]))[0])
        born = self._born.get(d.track_of[j], int(now.frame))
        return CollisionCause(
            self.seed,
            frame,
            j,
            self._cause(d, j, i),
            True,
            d.mode,
            held,
            d.vetoed,
            track_age=int(now.frame) - born,
            position_error=_r(np.hypot(*(obs.centers[i] / s - now.obstacle_pos[j]))),
            velocity_error=_r(np.hypot(*(v_hat - now.obstacle_vel[j]))),
            true_speed=_r(np.hypot(*now.obstacle_vel[j])),
            reported_static=not bool(np.any(obs.velocities[i] != 0.0)),
            since_change=int(since) if math.isfinite(since) else None,
            robot_error=_r(np.hypot(*(obs.robot / s - now.robot_pos))),
            warned_est=warned_est,
            warned_true=warned_true,
        )

    def _changed_at(self, cols: NDArray[np.int64]) -> NDArray[np.float64]:
        """The world frame of each disk's last change of true velocity (−inf: none yet)."""
        if self._changed is None:
            return np.full(len(cols), -np.inf)
        return self._changed[cols]

    def _cause(self, d: _Decision, j: int, i: int) -> Cause:
        """Which part of the estimate hid the collision with disk ``j`` (obs row ``i``)."""
        true, est = self._true(d, j), _estimated(d, i)
        if self._clear(d, true) >= MARGIN:
            return Cause.UNFORESEEN
        if self._clear(d, est) < MARGIN:
            return Cause.FORESEEN
        for cause, swapped in (
            (Cause.VELOCITY, replace(est, velocity=true.velocity)),
            (Cause.POSITION, replace(est, centre=true.centre, body=true.body)),
            (Cause.ROBOT, replace(est, robot=true.robot)),
        ):
            if self._clear(d, swapped) < MARGIN:
                return cause
        return Cause.COMBINED

    def _clear(self, d: _Decision, st: _State) -> float:
        """The veto's forecast clearance [px] of ``d``'s commanded step against one disk."""
        assert d.obs is not None
        speed = d.obs.robot_speed
        step = np.zeros(2) if d.heading is None else speed * np.array(
            [math.cos(d.heading), math.sin(d.heading)])  # fmt: skip
        out = forecast_clearance(st.robot, step[None, :], st.centre[None, :],
                                 st.velocity[None, :], np.array([st.body]), self.horizon,
                                 d.obs.box())  # fmt: skip
        return float(out[0])

    def _true(self, d: _Decision, j: int) -> _State:
        """Disk ``j`` and the robot as they were when ``d`` was decided (image px)."""
        s, now = self.scale, d.now
        body = float(now.obstacle_radius[j] + now.robot_radius) * s
        return _State(now.robot_pos * s, now.obstacle_pos[j] * s, now.obstacle_vel[j] * s, body)

    def _warnings(self, j: int) -> tuple[int | None, int | None]:
        """Frames before the contact at which the estimate / the truth first forecast it for
        the commanded step (the earliest decision kept; None: none did)."""
        est: int | None = None
        true: int | None = None
        n = len(self._history)
        for back, d in enumerate(self._history):
            if d.obs is None or len(d.now.obstacle_pos) <= j:
                continue
            ahead = n - back
            if true is None and self._clear(d, self._true(d, j)) < MARGIN:
                true = ahead
            i = d.det_of.get(j)
            if est is None and i is not None and self._clear(d, _estimated(d, i)) < MARGIN:
                est = ahead
        return est, true


@dataclass(frozen=True, slots=True)
class _State:
    """Robot position, one disk's centre and velocity, and its contact radius (image px)."""

    robot: NDArray[np.float64]
    centre: NDArray[np.float64]
    velocity: NDArray[np.float64]
    body: float


def _estimated(d: _Decision, i: int) -> _State:
    """Row ``i`` of the navigator's input and its robot (image px)."""
    assert d.obs is not None
    o = d.obs
    return _State(o.robot, o.centers[i], o.velocities[i], float(o.contact_radii[i]))


def _r(x: float) -> float:
    return round(float(x), 3)


def _buffer(now: WorldSnapshot, robot_speed: float) -> float:
    """The oracle's δ = v_m + v_c,max [world px]."""
    v = now.obstacle_vel
    return robot_speed + (float(np.hypot(v[:, 0], v[:, 1]).max()) if len(v) else 0.0)


def _blobs(perc: Perception) -> tuple[list[int], list[int], NDArray[np.float64]]:
    """The round (not discretised) obstacles: their indices in ``perc.obstacles``, their rows
    in the navigator's arrays (obstacles in order, a discretised one contributing one row per
    cell; :func:`backend.loop.pipeline.observation`) and their centres (M, 2) [px]."""
    which, rows, centres, at = [], [], [], 0
    for k, ob in enumerate(perc.obstacles):
        if ob.discretised:
            at += len(ob.cells)
            continue
        which.append(k)
        rows.append(at)
        centres.append(ob.center)
        at += 1
    return which, rows, np.array(centres, np.float64).reshape(-1, 2)
