"""One seeded simulated world shared by :class:`SimCamera` and :class:`SimCoils`.

The world advances in frames of Δ = ``scale.dt_s`` (0.04 s, 25 fps; paper table "Simulation
environment parameters").  Each :meth:`World.step`:

1. sets advected obstacles' velocity to their own drift plus the local flow (overdamped cells;
   only when ``advect_obstacles``, default: when a phantom is present), or plus
   ``obstacle_coupling`` × the local flow for cells on the floor (per cell, like the robot's c);
2. splits the frame into substeps so that neither a disk nor the robot moves more than
   ``max_fraction`` × the smallest radius per substep (no tunnelling), and in each substep
   moves the disks (:func:`step_disks`, elastic) and the rectangles (:func:`step_rects`, Fig.
   S9B), keeps the disks inside the phantom lumen, moves the robot by ``V = v_roll ĥ + c·u``
   (:mod:`.robot`) and pushes it out of obstacles (a rectangle by its true signed distance) and
   walls;
3. moves targets (reflecting at the image border), respawns cells that left through the
   outlet at the inlet, and counts collisions.

A *collision* is the start of a contact between the robot and one obstacle (or the wall): a
robot pressed against the same cell for 10 frames is one collision, ``contact_frames`` counts
frames with any contact.  All state changes hold ``self.lock``; ``snapshot()`` returns copies.

Pixel-space scenes set the robot's speed in px/frame through :meth:`World.frequency_for_speed`
(the inverse rolling model); :meth:`World.speed_for_frequency` is the forward map.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from hardware.protocols import FieldCommand
from hardware.sim.disks import Disks, n_substeps, step_disks
from hardware.sim.flow import FlowField, NoFlow
from hardware.sim.phantoms import Phantom
from hardware.sim.rects import Rects, push_out_of_rects, step_rects
from hardware.sim.rects import n_substeps as rect_substeps
from hardware.sim.robot import RollingRobot, frequency_for_speed, push_out_of_disks, rolling_speed

FloatArray = NDArray[np.float64]

__all__ = ["Target", "World", "WorldSnapshot"]


@dataclass
class Target:
    """A target point [px] moving at ``vel`` [px/frame] (zero for a fixed target)."""

    pos: FloatArray
    vel: FloatArray = field(default_factory=lambda: np.zeros(2))

    def __post_init__(self) -> None:
        self.pos = np.asarray(self.pos, float).reshape(2).copy()
        self.vel = np.asarray(self.vel, float).reshape(2).copy()


@dataclass(frozen=True, slots=True)
class WorldSnapshot:
    """True world state after frame ``frame`` (oracle mode input); arrays are copies."""

    frame: int
    t: float
    size: tuple[int, int]
    robot_pos: FloatArray
    robot_vel: FloatArray
    robot_radius: float
    command: FieldCommand
    obstacle_pos: FloatArray
    obstacle_vel: FloatArray
    obstacle_radius: FloatArray
    obstacle_static: NDArray[np.bool_]
    targets: FloatArray
    target_vel: FloatArray
    wall: NDArray[np.uint8] | None
    collisions: int
    wall_collisions: int
    contact_frames: int
    in_contact: bool
    rects: Rects = field(default_factory=Rects.empty)  # rectangular obstacles (copies)


class World:
    """Obstacles, optional phantom walls, flow, rolling robot and targets; seeded by ``seed``.

    ``rects`` are rectangular obstacles (Fig. S9B), moving in an open arena: a world holds disks
    or rectangles, not both, and no phantom with rectangles (they would not collide with each
    other's kind, nor keep to a lumen).  ``obstacle_coupling`` (N,) is the fraction of the local
    flow that advects each cell (None: all of it)."""

    def __init__(
        self,
        size: tuple[int, int],
        robot: RollingRobot,
        obstacles: Disks | None = None,
        *,
        phantom: Phantom | None = None,
        flow: FlowField | None = None,
        targets: tuple[Target, ...] = (),
        seed: int = 0,
        advect_obstacles: bool | None = None,
        max_fraction: float = 0.25,
        rects: Rects | None = None,
        obstacle_coupling: FloatArray | None = None,
    ) -> None:
        self.size = size
        self.robot = robot
        self.obstacles = obstacles if obstacles is not None else Disks.empty()
        self.rects = rects if rects is not None else Rects.empty()
        if self.rects.n and (self.obstacles.n or phantom is not None):
            raise ValueError("a world with rectangles holds no disks and no phantom")
        self.coupling = None if obstacle_coupling is None else np.asarray(obstacle_coupling, float)
        if self.coupling is not None and self.coupling.shape != (self.obstacles.n,):
            raise ValueError("obstacle_coupling needs one value per obstacle")
        self.phantom = phantom
        self.flow: FlowField = flow if flow is not None else NoFlow()
        self.targets = list(targets)
        self.rng = np.random.default_rng(seed)
        self.advect = phantom is not None if advect_obstacles is None else advect_obstacles
        self.max_fraction = max_fraction
        self.drift = self.obstacles.vel.copy()  # obstacles' own velocity when advected
        self.lock = threading.RLock()
        self.frame = 0
        self.collisions = 0
        self.wall_collisions = 0
        self.contact_frames = 0
        self._touching: set[int] = set()
        self._on_wall = False

    @property
    def dt(self) -> float:
        return self.robot.scale.dt_s

    def apply(self, command: FieldCommand) -> None:
        """Set the field the robot feels from the next step on (thread-safe)."""
        with self.lock:
            self.robot.command = command

    def set_rolling(self, kappa: float, step_out_hz: float) -> None:
        """The robot's slope κ and step-out frequency f_so [Hz] from the next step on
        (thread-safe): a speed model fitted on the rig (paper Fig. 8D)."""
        with self.lock:
            self.robot.params = replace(self.robot.params, kappa=kappa, step_out_hz=step_out_hz)

    def speed_for_frequency(self, frequency_hz: float) -> float:
        """Robot rolling speed v_roll [px/frame] at ``frequency_hz`` (no flow)."""
        return self.robot.scale.to_px_per_frame(rolling_speed(self.robot.params, frequency_hz))

    def frequency_for_speed(self, px_per_frame: float) -> float:
        """Field frequency [Hz] that rolls the robot at ``px_per_frame`` through the fluid."""
        um_s = self.robot.scale.to_um_per_s(px_per_frame)
        return frequency_for_speed(self.robot.params, um_s)

    def step(self) -> WorldSnapshot:
        """Advance one frame Δ; return the new snapshot."""
        with self.lock:
            self._step_locked()
            return self.snapshot()

    def _step_locked(self) -> None:
        disks, robot = self.obstacles, self.robot
        moving = ~disks.static
        if self.advect and disks.n:
            u = self.flow.velocity(disks.pos[moving])
            if self.coupling is not None:
                u = self.coupling[moving, None] * u
            disks.vel[moving] = self.drift[moving] + u
        start = robot.pos.copy()
        v_robot = robot.net_velocity(self.flow.velocity(robot.pos[None, :])[0])
        steps = self._substeps(float(np.hypot(*v_robot)))
        h = 1.0 / steps
        touched: set[int] = set()
        on_wall = False
        bounds = None if self.phantom is not None else self._bounds()
        rects, offset = self.rects, disks.n  # rectangle k is obstacle offset + k
        for _ in range(steps):
            step_disks(disks, bounds, dt=h, max_fraction=self.max_fraction)
            self._keep_disks_in_lumen()
            robot.pos += v_robot * h
            touched |= push_out_of_disks(robot.pos, robot.radius_px, disks)
            if rects.n:
                step_rects(rects, bounds, dt=h, max_fraction=self.max_fraction)
                pushed = push_out_of_rects(robot.pos, robot.radius_px, rects)
                touched |= {offset + k for k in pushed}
            on_wall |= self._keep_robot_inside()
        robot.pos += robot.brownian(self.rng, 1.0)
        on_wall |= self._keep_robot_inside()
        robot.vel = robot.pos - start
        self._count_contacts(touched, on_wall)
        self._move_targets()
        self._respawn()
        self.frame += 1

    def _bounds(self) -> tuple[float, float]:
        return (float(self.size[0]), float(self.size[1]))

    def _substeps(self, robot_speed: float) -> int:
        disks = self.obstacles
        r_min = min([self.robot.radius_px, *disks.radius.tolist()])
        if self.rects.n:
            r_min = min(r_min, float(self.rects.half.min()))
        n_robot = math.ceil(robot_speed / (self.max_fraction * r_min)) if robot_speed else 1
        n_rects = rect_substeps(self.rects, 1.0, self.max_fraction)
        return max(1, n_robot, n_substeps(disks, 1.0, self.max_fraction), n_rects)

    def _keep_disks_in_lumen(self) -> None:
        if self.phantom is None or self.obstacles.n == 0:
            return
        d = self.obstacles
        idx = np.flatnonzero(~d.static)
        pos, vel = d.pos[idx], d.vel[idx]
        self.phantom.contact.resolve(pos, vel, d.radius[idx], bounce=True)
        d.pos[idx], d.vel[idx] = pos, vel

    def _keep_robot_inside(self) -> bool:
        """Walls and image border stop the robot (inward velocity removed); True on contact."""
        r = self.robot
        hit = False
        if self.phantom is not None:
            pos, vel = r.pos[None, :].copy(), np.zeros((1, 2))
            hit = self.phantom.contact.resolve(pos, vel, np.array([r.radius_px]), False) > 0
            r.pos[:] = pos[0]
        w, h = self._bounds()
        r.pos[0] = min(max(r.pos[0], r.radius_px), w - r.radius_px)
        r.pos[1] = min(max(r.pos[1], r.radius_px), h - r.radius_px)
        return hit

    def _count_contacts(self, touched: set[int], on_wall: bool) -> None:
        self.collisions += len(touched - self._touching)
        self.wall_collisions += int(on_wall and not self._on_wall)
        self.contact_frames += int(bool(touched) or on_wall)
        self._touching, self._on_wall = touched, on_wall

    def _move_targets(self) -> None:
        w, h = self._bounds()
        for t in self.targets:
            t.pos += t.vel
            for axis, size in enumerate((w, h)):
                if t.pos[axis] < 0 or t.pos[axis] > size:
                    t.vel[axis] = -t.vel[axis]
                    t.pos[axis] = min(max(t.pos[axis], 0.0), size)

    def _respawn(self) -> None:
        """Cells advected out of the image re-enter at a random inlet point clear of the robot."""
        if self.phantom is None or self.obstacles.n == 0:
            return
        d = self.obstacles
        w, h = self._bounds()
        r = d.radius
        out = ~d.static & (
            (d.pos[:, 0] < -r) | (d.pos[:, 0] > w + r) | (d.pos[:, 1] < -r) | (d.pos[:, 1] > h + r)
        )
        out |= ~d.static & (self.phantom.contact.distance(d.pos) < -r)
        if not np.any(out):
            return
        inlet = self.phantom.inlet_points(margin=float(r.max()) + 1.0)
        clear = np.hypot(*(inlet - self.robot.pos).T) > self.robot.radius_px + r.max() + 2.0
        if np.any(clear):  # never drop a cell onto the robot
            inlet = inlet[clear]
        pick = self.rng.integers(0, len(inlet), size=int(out.sum()))
        d.pos[out] = inlet[pick]

    def snapshot(self) -> WorldSnapshot:
        """Copy of the true state (thread-safe)."""
        with self.lock:
            d, r = self.obstacles, self.robot
            targets = np.array([t.pos for t in self.targets]).reshape(-1, 2)
            target_vel = np.array([t.vel for t in self.targets]).reshape(-1, 2)
            return WorldSnapshot(
                frame=self.frame,
                t=self.frame * self.dt,
                size=self.size,
                robot_pos=r.pos.copy(),
                robot_vel=r.vel.copy(),
                robot_radius=r.radius_px,
                command=r.command,
                obstacle_pos=d.pos.copy(),
                obstacle_vel=d.vel.copy(),
                obstacle_radius=d.radius.copy(),
                obstacle_static=d.static.copy(),
                targets=targets,
                target_vel=target_vel,
                wall=None if self.phantom is None else self.phantom.wall,
                collisions=self.collisions,
                wall_collisions=self.wall_collisions,
                contact_frames=self.contact_frames,
                in_contact=bool(self._touching) or self._on_wall,
                rects=self.rects.copy(),
            )
