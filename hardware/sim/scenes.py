"""Scene builders for the paper's simulations (Fig. 6A/E/F, Figs. S5E, S6, S7, S9B, S10A;
Table 1 "Simulation environment parameters") and its microfluidic chip (Figs. 7H, 8A).  Each
returns a :class:`Scene`: a seeded :class:`World` plus what the runner needs to drive it —
targets in visiting order and, per target, the commanded rolling speed [px/frame] and the
field frequency [Hz] that produces it.

Pixel scenes are tied to physics through the robot: a 10 µm bead (R = 5 µm) drawn with
radius R_px gives the scale ``5/R_px`` µm/px, and the rolling preset turns px/frame into Hz.
Speeds are rolling speeds through the fluid; flow adds ``c·u`` on top (:mod:`.robot`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from hardware.sim.disks import Disks, random_disks
from hardware.sim.perturb import Perturbations
from hardware.sim.phantoms import PHANTOMS, Phantom, straight
from hardware.sim.pump import DEFAULT_DEPTH_UM, SimPump
from hardware.sim.rects import random_rects
from hardware.sim.robot import PRESETS, RollingRobot, Scale
from hardware.sim.world import Target, World

__all__ = [
    "PAPER_FLOW_UL_MIN",
    "SCENES",
    "Scene",
    "blood",
    "chip_channel",
    "common_direction",
    "dense_field",
    "flow_channel",
    "maze",
    "open_field",
    "random_motion",
    "rectangles",
    "single_obstacle",
    "static_field",
    "vascular_phantom",
    "wall_contact",
    "with_touching",
]

#: Field amplitude B0 [mT] used by scenes (the rolling model does not depend on it).
DEFAULT_AMPLITUDE_MT = 5.0


@dataclass(frozen=True)
class Scene:
    """A world and its mission: visit ``world.targets`` in order at ``speeds_px`` [px/frame].
    ``look`` is how the microscope draws its cells (``blood``: every cell a red blood cell),
    merged into any hard-camera perturbations by :meth:`camera`.  ``min_area`` [px²] is the
    smallest blob the rig's segmentation keeps at this scene's optics, as a real rig's config
    sets it (``[segmentation] min_area``); None keeps the software's default."""

    name: str
    world: World
    speeds_px: tuple[float, ...]
    frequencies_hz: tuple[float, ...]
    amplitude_mt: float = DEFAULT_AMPLITUDE_MT
    look: Perturbations = Perturbations()
    min_area: float | None = None

    def camera(self, perturb: Perturbations) -> Perturbations:
        """``perturb`` with the scene's own cell looks (the larger fraction of each)."""
        return replace(perturb, rbc=max(perturb.rbc, self.look.rbc),
                       out_of_focus=max(perturb.out_of_focus, self.look.out_of_focus))  # fmt: skip


def open_field(
    seed: int,
    *,
    name: str = "open-field",
    size: tuple[int, int] = (2000, 2000),
    n_dynamic: int = 50,
    n_static: int = 5,
    radius_range: tuple[float, float] = (25.0, 50.0),
    speed_range: tuple[float, float] = (4.0, 8.0),
    robot_radius: float = 25.0,
    robot_speed: float = 10.0,
    common_heading: float | None = None,
    target_speed: float = 0.0,
) -> Scene:
    """Rectangular arena, start upper-left, target lower-right (elastic obstacles, no flow).

    ``common_heading`` [rad] gives every dynamic obstacle the same direction; ``target_speed``
    [px/frame] > 0 makes the target move in a random one of 16 directions.
    """
    rng = np.random.default_rng(seed)
    w, h = size
    margin = 2.4 * robot_radius
    start, goal = (margin, margin), (w - margin, h - margin)
    clear = [(*start, 2.0 * robot_radius), (*goal, 2.0 * robot_radius)]
    disks = random_disks(
        rng, n_dynamic, n_static, radius_range, speed_range, size, keep_clear=clear, gap=2.0
    )
    if common_heading is not None:
        speed = np.hypot(disks.vel[:, 0], disks.vel[:, 1])
        disks.vel[:] = speed[:, None] * [math.cos(common_heading), math.sin(common_heading)]
    params = PRESETS["no-flow-35hz"]
    robot = RollingRobot(
        np.asarray(start), robot_radius, Scale.for_robot(params.radius_um, robot_radius), params
    )
    k = int(rng.integers(0, 16))
    tvel = target_speed * np.array([math.cos(k * math.pi / 8), math.sin(k * math.pi / 8)])
    world = World(size, robot, disks, targets=(Target(np.asarray(goal), tvel),), seed=seed)
    f = world.frequency_for_speed(robot_speed)
    return Scene(name, world, (robot_speed,), (f,))


def dense_field(
    seed: int, *, moving_target: bool = False, size: tuple[int, int] = (2000, 2000)
) -> Scene:
    """Paper Fig. 6A (6E with ``moving_target``): 2000² px, 50 dynamic + 5 static obstacles,
    radii 25–50 px, speeds 4–8 px/frame in 16 directions, robot R = 25 px at 10 px/frame."""
    name = "moving-target" if moving_target else "dense-fixed-target"
    target_speed = 3.0 if moving_target else 0.0
    return open_field(seed, name=name, size=size, target_speed=target_speed)


def vascular_phantom(
    seed: int,
    *,
    phantom: str = "bifurcation",
    name: str = "vascular-phantom",
    target_speed: float = 0.0,
    n_dynamic: int = 24,
    n_static: int = 6,
    obstacle_radius: float = 10.0,
    robot_radius: float = 8.0,
    mean_flow: float = 2.0,
    upstream_speed: float = 3.0,
    downstream_speed: float = 5.0,
    against_wall: bool = False,
) -> Scene:
    """Paper Fig. 6F (other phantoms: Fig. S7C, E): vessel walls, 10 px cells advected by flow
    (left → right), robot R = 8 px.

    The robot starts in the upper-right branch, rolls upstream to target 1 in the parent
    vessel at ``upstream_speed`` and then downstream to target 2 in the lower branch at
    ``downstream_speed`` [px/frame].  ``mean_flow`` is the inlet mean flow [px/frame]
    (cells on the axis move at 1.5×; the rolling robot feels ``c`` × the local flow).
    ``target_speed`` [px/frame] > 0 moves target 2 along the vessel (+x, reflected at the image
    border; Fig. S7D) — meant for the ``straight`` phantom, where that stays in the lumen.
    ``against_wall`` moves the start against the nearest wall (:func:`_against_wall`).
    """
    rng = np.random.default_rng(seed)
    ph = PHANTOMS[phantom]()
    start, t1, t2 = _mission_points(ph)
    if against_wall:
        start = _against_wall(ph, start, robot_radius)
    clear = [(*p, 3.0 * robot_radius) for p in (start, t1, t2)]
    disks = _disks_in_lumen(rng, ph, n_dynamic, n_static, obstacle_radius, clear)
    params = PRESETS["flow-40hz"]
    robot = RollingRobot(
        np.asarray(start), robot_radius, Scale.for_robot(params.radius_um, robot_radius), params
    )
    targets = (Target(np.asarray(t1)), Target(np.asarray(t2), np.array([target_speed, 0.0])))
    world = World(ph.size, robot, disks, phantom=ph, flow=ph.flow(mean_flow), targets=targets,
                  seed=seed)  # fmt: skip
    speeds = (upstream_speed, downstream_speed)
    freqs = tuple(world.frequency_for_speed(s) for s in speeds)
    return Scene(name, world, speeds, freqs)


def flow_channel(
    seed: int,
    *,
    size: tuple[int, int] = (1600, 400),
    half_width: float = 150.0,
    robot_radius: float = 10.0,
    robot_x: float = 0.35,
    preset: str = "flow-40hz",
    robot_speed: float = 5.0,
) -> Scene:
    """Paper Fig. 8A: a straight channel across the image (flow left → right), no cells, the
    robot (R = ``robot_radius`` px) on its axis at ``robot_x`` × the width, and no flow until a
    pump (:class:`hardware.sim.pump.SimPump`) sets one.  The target is on the axis downstream.
    The image shows the channel's width; its depth is the pump's business (``depth_um``).
    At its defaults the channel is 300 µm wide (0.5 µm/px), narrower than the paper's chip, which
    :func:`chip_channel` builds (the ``flow-channel`` scenario)."""
    w, h = size
    ph = straight(size, half_width)
    params = PRESETS[preset]
    start = np.array([robot_x * w, h / 2])
    robot = RollingRobot(
        start, robot_radius, Scale.for_robot(params.radius_um, robot_radius), params
    )
    goal = Target(np.array([0.8 * w, h / 2]))
    world = World(ph.size, robot, Disks.empty(), phantom=ph, flow=ph.flow(0.0), targets=(goal,),
                  seed=seed)  # fmt: skip
    return Scene("flow-channel", world, (robot_speed,), (world.frequency_for_speed(robot_speed),))


#: The paper's flow rate through its chip [µL/min]: ū ≈ 400 µm/s (Fig. 7H) in a channel
#: 1000 µm wide and 200 µm deep (Materials and Methods; Fig. 8A), Q = ū·w·D.
PAPER_FLOW_UL_MIN = 4.8
CHIP_WIDTH_UM = 1000.0
#: A red blood cell's diameter [µm] (the Evans–Fung cell of :mod:`hardware.sim.optics`).
RBC_DIAMETER_UM = 7.82
#: Among cells, the segmentation keeps blobs down to this fraction of a face-on cell's area:
#: the bench console's speck rule (``backend.vision.auto.SPECK_FRACTION``).  A tumbling cell
#: seen nearly edge-on is a dark blob of 10–30 px² at 0.625 µm/px, under the default 30 px².
CELL_SPECK_FRACTION = 0.1


def chip_channel(
    seed: int,
    *,
    name: str = "flow-channel",
    flow_ul_min: float = PAPER_FLOW_UL_MIN,
    depth_um: float = DEFAULT_DEPTH_UM,
    n_cells: int = 0,
    robot_radius: float = 8.0,
    length: int = 2000,
    frequency_hz: float = 40.0,
    stops: tuple[float, ...] = (0.5, 0.85, 0.15),
) -> Scene:
    """The paper's chip (Fig. 8A): one straight channel ``CHIP_WIDTH_UM`` wide and ``depth_um``
    deep across the image, at the scale of a 10 µm bead drawn with radius ``robot_radius`` [px]
    (0.625 µm/px for 8 px), fed at ``flow_ul_min`` [µL/min] by a syringe pump
    (:class:`hardware.sim.pump.SimPump` converts the rate through the cross-section: 4.8 µL/min
    is ū = 400 µm/s).  The robot rolls at ``frequency_hz`` (40 Hz, the paper's flow
    experiments; ``flow-40hz`` preset) through the points ``stops`` (fractions of the length,
    on the axis): the first is the start, the others the targets in order.

    ``n_cells`` red blood cells (Fig. 7H; Movie S9, S10: "flowing human red blood cells"; their
    number is our choice, the paper gives none) of diameter ``RBC_DIAMETER_UM`` are drawn as
    biconcave discs that spin and tumble (:func:`hardware.sim.optics.draw_rbc`; the world's
    disk is the outline's bound).  Cells that can meet a bead rolling on the floor lie within
    its height: each cell's centre height z is uniform in [a, 2R] (a its radius, R the bead's)
    and it is advected at the fluid speed there, 6(z/D)(1 − z/D) × the depth-averaged flow,
    as the bead's own coupling ``c`` is derived (:mod:`hardware.sim.robot`)."""
    rng = np.random.default_rng(seed)
    params = PRESETS["flow-40hz"]
    scale = Scale.for_robot(params.radius_um, robot_radius)
    half_width = 0.5 * CHIP_WIDTH_UM / scale.um_per_px
    height = int(math.ceil(2.0 * half_width + 100.0))
    ph = straight((length, height), half_width)
    points = [np.array([f * (length - 1), height / 2.0]) for f in stops]
    robot = RollingRobot(points[0], robot_radius, scale, params)
    disks, coupling = Disks.empty(), None
    if n_cells:
        a = 0.5 * RBC_DIAMETER_UM
        clear = [(float(p[0]), float(p[1]), 3.0 * robot_radius) for p in points]
        disks = _disks_in_lumen(rng, ph, n_cells, 0, a / scale.um_per_px, clear)
        z = rng.uniform(a, 2.0 * params.radius_um, size=n_cells) / depth_um
        coupling = 6.0 * z * (1.0 - z)
    targets = tuple(Target(p) for p in points[1:])
    world = World(ph.size, robot, disks, phantom=ph, flow=ph.flow(0.0), targets=targets,
                  seed=seed, obstacle_coupling=coupling)  # fmt: skip
    SimPump(world, depth_um).set_flow(flow_ul_min)
    speed = world.speed_for_frequency(frequency_hz)
    look = Perturbations(rbc=1.0 if n_cells else 0.0)
    cell_px = 0.5 * RBC_DIAMETER_UM / scale.um_per_px
    min_area = CELL_SPECK_FRACTION * math.pi * cell_px**2 if n_cells else None
    return Scene(name, world, (speed,) * len(targets), (frequency_hz,) * len(targets), look=look,
                 min_area=min_area)  # fmt: skip


def blood(seed: int, *, flow_ul_min: float = PAPER_FLOW_UL_MIN, n_cells: int = 150) -> Scene:
    """Fig. 7H, Movies S9–S10: the chip's channel with flowing red blood cells (ū ≈ 400 µm/s at
    the paper's rate); the robot rolls upstream to target 1, then downstream to target 2, at
    40 Hz (:func:`chip_channel`)."""
    return chip_channel(seed, name="blood", flow_ul_min=flow_ul_min, n_cells=n_cells,
                        stops=(0.85, 0.15, 0.6))  # fmt: skip


def rectangles(
    seed: int,
    *,
    size: tuple[int, int] = (2000, 2000),
    n_dynamic: int = 50,
    n_static: int = 5,
    long_range: tuple[float, float] = (50.0, 120.0),
    aspect_range: tuple[float, float] = (1.0, 4.0),
    speed_range: tuple[float, float] = (4.0, 8.0),
    robot_radius: float = 25.0,
    robot_speed: float = 10.0,
) -> Scene:
    """Fig. S9B (Movie S5 ii): Fig. 6A's arena with rectangular obstacles
    (:mod:`hardware.sim.rects`), 50 moving at 4–8 px/frame in 16 directions and 5 static, long
    side 50–120 px, aspect 1–4, orientation uniform; robot R = 25 px at 10 px/frame from the
    upper-left to the lower-right corner.  The paper gives no numbers for this scene; these
    are Fig. 6A's, with sides that cover about the same range of sizes as its 25–50 px radii."""
    rng = np.random.default_rng(seed)
    w, h = size
    margin = 2.4 * robot_radius
    start, goal = (margin, margin), (w - margin, h - margin)
    clear = [(*start, 2.0 * robot_radius), (*goal, 2.0 * robot_radius)]
    rects = random_rects(rng, n_dynamic, n_static, long_range, aspect_range, speed_range, size,
                         keep_clear=clear, gap=2.0)  # fmt: skip
    params = PRESETS["no-flow-35hz"]
    robot = RollingRobot(
        np.asarray(start), robot_radius, Scale.for_robot(params.radius_um, robot_radius), params
    )
    world = World(size, robot, targets=(Target(np.asarray(goal)),), seed=seed, rects=rects)
    return Scene("rectangles", world, (robot_speed,), (world.frequency_for_speed(robot_speed),))


def wall_contact(seed: int) -> Scene:
    """The hard-camera suite's robot against a vessel wall (issue #14): the straight channel of
    Fig. S7C with the robot starting against the nearest wall (1.5–2 px from it), its dark cap
    beside the dark wall band."""
    return vascular_phantom(seed, phantom="straight", name="wall-contact", against_wall=True)


def with_touching(scene: Scene, pairs: int, seed: int) -> Scene:
    """``scene`` with ``pairs`` pairs of its moving cells in contact (the hard-camera suite's
    touching cells): for each pair, one cell is moved against the other, in a random direction
    drawn from ``seed``, and given its velocity, so the two drift on as one doublet until a
    collision parts them.  The cell count is unchanged.  ValueError if there are too few
    moving cells, or no free place for a pair after many tries."""
    if pairs == 0:
        return scene
    world = scene.world
    d = world.obstacles
    moving = np.flatnonzero(~d.static)
    if len(moving) < 2 * pairs:
        raise ValueError(f"{scene.name} has {len(moving)} moving cells, too few for {pairs} pairs")
    rng = np.random.default_rng([seed, 7])
    pos, vel = d.pos.copy(), d.vel.copy()
    order = rng.permutation(moving)
    anchors, movers = list(order[:pairs]), list(order[pairs:])
    robot = (*world.robot.pos, 2.0 * world.robot.radius_px)
    clear = [robot] + [(*t.pos, 2.0 * world.robot.radius_px) for t in world.targets]
    for i in anchors:
        j = _place_partner(rng, world, pos, d.radius, int(i), movers, clear)
        movers.remove(j)
        vel[j] = vel[i]
    world.obstacles = Disks(pos, vel, d.radius.copy(), d.static.copy())
    world.drift = world.obstacles.vel.copy()
    return scene


def _place_partner(
    rng: np.random.Generator,
    world: World,
    pos: np.ndarray,
    radius: np.ndarray,
    i: int,
    movers: list[int],
    clear: list[tuple[float, float, float]],
    tries: int = 200,
) -> int:
    """Move one of ``movers`` against cell ``i`` (in ``pos``, in place); its index."""
    w, h = world.size
    for _ in range(tries):
        j = movers[int(rng.integers(len(movers)))]
        a = rng.uniform(0.0, 2.0 * math.pi)
        c = pos[i] + (radius[i] + radius[j]) * np.array([math.cos(a), math.sin(a)])
        rj = radius[j]
        if not (rj <= c[0] <= w - rj and rj <= c[1] <= h - rj):
            continue
        if world.phantom is not None and world.phantom.contact.distance(c[None, :])[0] < rj + 2.0:
            continue
        gap = np.hypot(*(pos - c).T) - radius - rj
        gap[[i, j]] = np.inf
        if gap.min() < 2.0 or any(math.hypot(c[0] - x, c[1] - y) < r + rj for x, y, r in clear):
            continue
        pos[j] = c
        return j
    raise ValueError(f"no free place for a touching pair in {world.size[0]}×{world.size[1]} px")


def maze(seed: int, *, robot_radius: float = 8.0, robot_speed: float = 5.0) -> Scene:
    """Fig. S5E: the :func:`hardware.sim.phantoms.maze` corridors, no flow, no cells; from
    the upper-left corridor end to the lower-right one.  ``seed`` only jitters the start and
    target by up to 10 px along their corridors (the maze itself is fixed)."""
    rng = np.random.default_rng(seed)
    ph = PHANTOMS["maze"]()
    pts = np.asarray(ph.branches[0].points, float)
    start = pts[0] + [30.0 + rng.uniform(0.0, 10.0), 0.0]
    goal = pts[-1] - [30.0 + rng.uniform(0.0, 10.0), 0.0]
    params = PRESETS["no-flow-35hz"]
    robot = RollingRobot(
        start, robot_radius, Scale.for_robot(params.radius_um, robot_radius), params
    )
    empty = Disks(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros(0, bool))
    world = World(ph.size, robot, empty, phantom=ph, targets=(Target(goal),), seed=seed)
    return Scene("maze", world, (robot_speed,), (world.frequency_for_speed(robot_speed),))


def single_obstacle(
    seed: int,
    *,
    size: tuple[int, int] = (1000, 1000),
    radius: float = 50.0,
    robot_radius: float = 25.0,
    robot_speed: float = 10.0,
) -> Scene:
    """Fig. S10A: one obstacle crossing the start→target diagonal, timed (from the seed: speed
    4–8 px/frame, ±15 frames) to reach the diagonal's midpoint when the robot does."""
    rng = np.random.default_rng(seed)
    w, h = size
    margin = 2.4 * robot_radius
    start, goal = np.array([margin, margin]), np.array([w - margin, h - margin])
    mid = 0.5 * (start + goal)
    across = np.array([1.0, -1.0]) / math.sqrt(2.0)  # perpendicular to the diagonal
    speed = float(rng.uniform(4.0, 8.0))
    frames = (float(np.linalg.norm(mid - start)) - radius - robot_radius) / robot_speed
    lead = frames + float(rng.uniform(-15.0, 15.0))
    side = 1.0 if rng.random() < 0.5 else -1.0
    pos = mid + side * across * speed * max(lead, 1.0)
    disks = Disks(pos[None, :], -side * speed * across[None, :], np.array([radius]),
                  np.zeros(1, bool))  # fmt: skip
    params = PRESETS["no-flow-35hz"]
    robot = RollingRobot(
        start, robot_radius, Scale.for_robot(params.radius_um, robot_radius), params
    )
    world = World(size, robot, disks, targets=(Target(goal),), seed=seed)
    return Scene(
        "single-obstacle", world, (robot_speed,), (world.frequency_for_speed(robot_speed),)
    )


def static_field(seed: int) -> Scene:
    """Fig. S6: 30 static obstacles (radii 25–50 px); online replanning shortens the route."""
    return open_field(seed, name="static-field", n_dynamic=0, n_static=30)


def random_motion(seed: int) -> Scene:
    """Fig. S7A: 30 slowly moving obstacles (2–4 px/frame, 16 directions).  The paper gives no
    numbers for this scene; these are our choice ("slow-moving obstacles")."""
    return open_field(seed, name="random-motion", n_dynamic=30, n_static=0, speed_range=(2, 4))


def common_direction(seed: int) -> Scene:
    """Fig. S7B: 30 obstacles translating along 3π/4 (across the start→target diagonal) at
    2–4 px/frame; numbers are our choice, the paper gives none."""
    return open_field(seed, name="common-direction", n_dynamic=30, n_static=0,
                      speed_range=(2, 4), common_heading=3 * math.pi / 4)  # fmt: skip


#: Every scene builder by its ``parkour sim`` name; the one place scenes are defined
#: (:mod:`backend.scenarios.registry` adds only navigation settings).
SCENES: dict[str, Callable[[int], Scene]] = {
    "static-field": static_field,
    "random-motion": random_motion,
    "common-direction": common_direction,
    "dense-fixed-target": dense_field,
    "moving-target": lambda seed: dense_field(seed, moving_target=True),
    "vascular-phantom": vascular_phantom,
    "straight-phantom": lambda seed: vascular_phantom(
        seed, phantom="straight", name="straight-phantom"
    ),
    "curved-phantom": lambda seed: vascular_phantom(seed, phantom="curved", name="curved-phantom"),
    "phantom-moving-target": lambda seed: vascular_phantom(
        seed, phantom="straight", name="phantom-moving-target", target_speed=1.0
    ),
    "maze": maze,
    "single-obstacle": single_obstacle,
    "wall-contact": wall_contact,
    "rectangles": rectangles,
    "flow-channel": chip_channel,
    "blood": blood,
}


def _mission_points(ph: Phantom) -> tuple[tuple[float, float], ...]:
    """Start near the outlet end of the second branch (or of the only one), target 1 near the
    inlet, target 2 near the outlet end of the last branch."""
    first = np.asarray(ph.branches[0].points, float)
    second = np.asarray(ph.branches[min(1, len(ph.branches) - 1)].points, float)
    last = np.asarray(ph.branches[-1].points, float)

    def along(pts: np.ndarray, frac: float) -> tuple[float, float]:
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        q = frac * s[-1]
        return (float(np.interp(q, s, pts[:, 0])), float(np.interp(q, s, pts[:, 1])))

    if len(ph.branches) == 1:
        return along(first, 0.85), along(first, 0.15), along(first, 0.6)
    return along(second, 0.85), along(first, 0.25), along(last, 0.85)


def _against_wall(ph: Phantom, start: tuple[float, float], radius: float) -> tuple[float, float]:
    """The pixel nearest ``start`` where a robot of ``radius`` [px] is 1.5–2 px from the wall:
    against it in the image, but not yet a contact (which the world would count as a
    collision)."""
    sdf = ph.contact.sdf
    iy, ix = np.nonzero((sdf > radius + 1.5) & (sdf <= radius + 2.0))
    if len(ix) == 0:
        raise ValueError(f"the {ph.name} phantom has no room for a robot of radius {radius} px")
    k = int(np.argmin(np.hypot(ix - start[0], iy - start[1])))
    return (float(ix[k]), float(iy[k]))


def _disks_in_lumen(
    rng: np.random.Generator,
    ph: Phantom,
    n_dynamic: int,
    n_static: int,
    radius: float,
    keep_clear: list[tuple[float, float, float]],
    max_tries: int = 20000,
) -> Disks:
    """Non-overlapping disks whose centres lie ≥ radius + 2 px inside the lumen."""
    w, h = ph.size
    centres: list[np.ndarray] = []
    tries = 0
    while len(centres) < n_dynamic + n_static:
        tries += 1
        if tries > max_tries:
            raise ValueError("could not place obstacles in the phantom")
        c = rng.uniform([0.0, 0.0], [w - 1.0, h - 1.0])
        if ph.contact.distance(c[None, :])[0] < radius + 2.0:
            continue
        others = [(x, y, rr) for x, y, rr in keep_clear] + [(p[0], p[1], radius) for p in centres]
        if all(math.hypot(c[0] - x, c[1] - y) >= rr + radius + 2.0 for x, y, rr in others):
            centres.append(c)
    n = len(centres)
    static = np.arange(n) >= n_dynamic
    return Disks(np.array(centres), np.zeros((n, 2)), np.full(n, radius), static)
