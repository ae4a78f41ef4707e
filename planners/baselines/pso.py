"""Particle swarm path optimisation (paper, Supplementary Text, Algorithm "PSO-based obstacle
avoidance"; after Yang et al. 2019).

A cubic spline (``scipy.interpolate.CubicSpline``) interpolates S, K interior nodes and E.
It is built in a frame rotated onto S→E: abscissa u ∈ [0, D] along the ideal line
(D = ‖E − S‖ [px]) and ordinate v perpendicular to it, so every direction works.  Node and
waypoint abscissae are fixed and uniform; PSO optimises only the K node ordinates.

* Cost (paper Eq. for Cost): ``L·(1 + C_v·V)``, with L the polyline length of the J + 1
  waypoints and V = Σ_i Σ_j max(1 − d_ij / r_i, 0) the soft overlap penalty, C_v = 100.
  The paper takes d_ij = ‖w_j − c_i‖ at the waypoints only; with 50 waypoints over
  ~2700 px they are ~55 px apart and the segments between them clip 75 px zones unseen.
  By default d_ij is therefore the exact distance from c_i to *segment* j, so V = 0 exactly
  when the polyline is valid (``segment_penalty=False`` restores the paper's form).
* Clerc–Kennedy constriction: φ1 = φ2 = 2.05, χ ≈ 0.729, w = χ, c1 = χφ1, c2 = χφ2;
  w ← w·w_damp after every generation (the paper's "damping factor 0.9").
* Positions are clamped to [v_min, v_max] (the workspace's extent across S→E, or ±D/2
  without bounds), velocities to ±``velocity_fraction``·(v_max − v_min).
* The straight line (v = 0) is the initial global best.  P = 100 particles for ≤ 30
  obstacles, 200 above; G = 50 generations; 50 waypoints (J = 49 segments).

The swarm is vectorised over particles.  PSO does not guarantee feasibility: the best
waypoint polyline is validated exactly and reported FAILED when it clips a zone
(``info["invalid_length"]`` keeps its length [px]).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from planners.geometry import (
    endpoint_status,
    insert_waypoints,
    path_is_valid,
    polyline_length,
)
from planners.registry import PlannerOptions
from planners.sequential import plan_2d
from planners.types import FloatArray, Plan, PlanStatus, Problem, failed_plan, stopwatch

NAME = "pso"


def constriction(phi1: float = 2.05, phi2: float = 2.05, k: float = 1.0) -> float:
    """Clerc–Kennedy χ = 2k / |2 − φ − sqrt(φ² − 4φ)|, φ = φ1 + φ2 (≈ 0.7298)."""
    phi = phi1 + phi2
    return float(2.0 * k / abs(2.0 - phi - np.sqrt(phi * phi - 4.0 * phi)))


@dataclass(frozen=True, slots=True)
class PSOConfig:
    """Hyper-parameters; ``particles = None`` picks 100 (≤ 30 obstacles) or 200."""

    nodes: int = 5
    waypoints: int = 50
    particles: int | None = None
    generations: int = 50
    penalty: float = 100.0  # C_v
    phi1: float = 2.05
    phi2: float = 2.05
    damping: float = 0.9  # w_damp
    velocity_fraction: float = 0.2
    segment_penalty: bool = True  # φ on segment distance (False: the paper's waypoints only)


@dataclass(slots=True)
class SwarmResult:
    """Best node ordinates, its waypoints (S … E) [px] and the global-best cost per generation."""

    best: FloatArray
    waypoints: FloatArray
    cost: float
    violation: float
    history: list[float] = field(default_factory=list)


class _Frame:
    """Rotated frame: p = S + u·d̂ + v·n̂ with d̂ along S→E."""

    def __init__(self, problem: Problem) -> None:
        delta = problem.goal - problem.start
        self.length = float(np.linalg.norm(delta))
        self.d = delta / self.length
        self.n = np.array([-self.d[1], self.d[0]])
        self.origin, self.goal = problem.start, problem.goal
        self.v_range = self._v_range(problem)

    def _v_range(self, problem: Problem) -> tuple[float, float]:
        if problem.bounds is None:
            return -0.5 * self.length, 0.5 * self.length
        w, h = problem.bounds[:2]
        corners = np.array([[0.0, 0.0], [w, 0.0], [0.0, h], [w, h]]) - self.origin
        v = corners @ self.n
        return float(min(v.min(), 0.0)), float(max(v.max(), 0.0))

    def to_world(self, u: FloatArray, v: FloatArray) -> FloatArray:
        """(J,) abscissae and (J, P) ordinates → (P, J, 2) points [px]."""
        return (
            self.origin[None, None, :]
            + u[None, :, None] * self.d[None, None, :]
            + v.T[:, :, None] * self.n[None, None, :]
        )


class _Cost:
    """Vectorised Cost(W) = L·(1 + C_v·V) for a batch of node ordinates (P, K)."""

    def __init__(self, problem: Problem, frame: _Frame, cfg: PSOConfig) -> None:
        self.frame, self.cfg = frame, cfg
        self.knots = np.linspace(0.0, frame.length, cfg.nodes + 2)
        self.samples = np.linspace(0.0, frame.length, cfg.waypoints)
        self.centers, self.radii = problem.centers, problem.radii

    def waypoints(self, y: FloatArray) -> FloatArray:
        ends = np.zeros((len(y), 1))
        ordinates = np.hstack([ends, y, ends]).T  # (K + 2, P)
        v = CubicSpline(self.knots, ordinates, axis=0)(self.samples)  # (J, P)
        pts = self.frame.to_world(self.samples, v)
        pts[:, 0], pts[:, -1] = self.frame.origin, self.frame.goal  # exactly S and E
        return pts

    def __call__(self, y: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(cost, violation V) per particle."""
        pts = self.waypoints(y)
        length = np.linalg.norm(np.diff(pts, axis=1), axis=2).sum(axis=1)
        if len(self.radii) == 0:
            return length, np.zeros(len(y))
        dist = (
            self._segment_distances(pts) if self.cfg.segment_penalty else self._point_distances(pts)
        )
        overlap = np.maximum(1.0 - dist / self.radii, 0.0).sum(axis=(1, 2))
        return length * (1.0 + self.cfg.penalty * overlap), overlap

    def _point_distances(self, pts: FloatArray) -> FloatArray:
        """‖w_j − c_i‖ for every particle, waypoint and zone, (P, J, N) [px]."""
        return np.linalg.norm(pts[:, :, None, :] - self.centers[None, None], axis=3)

    def _segment_distances(self, pts: FloatArray) -> FloatArray:
        """Exact distance from each zone centre to each waypoint segment, (P, J − 1, N) [px]."""
        ab = np.diff(pts, axis=1)
        abx, aby = ab[..., 0, None], ab[..., 1, None]
        acx = self.centers[:, 0] - pts[:, :-1, 0, None]
        acy = self.centers[:, 1] - pts[:, :-1, 1, None]
        den = np.maximum(abx * abx + aby * aby, 1e-300)
        t = np.clip((acx * abx + acy * aby) / den, 0.0, 1.0)
        acx -= t * abx
        acy -= t * aby
        return np.sqrt(acx * acx + acy * acy)


def optimise(problem: Problem, cfg: PSOConfig, seed: int) -> SwarmResult:
    """Algorithm "PSO-based obstacle avoidance" for a via-free problem with S ≠ E."""
    rng = np.random.default_rng(seed)
    frame = _Frame(problem)
    cost_fn = _Cost(problem, frame, cfg)
    n_particles = cfg.particles or (100 if len(problem.radii) <= 30 else 200)
    lo, hi = frame.v_range
    vmax = cfg.velocity_fraction * (hi - lo)
    chi = constriction(cfg.phi1, cfg.phi2)
    inertia, c1, c2 = chi, chi * cfg.phi1, chi * cfg.phi2
    y = rng.uniform(lo, hi, (n_particles, cfg.nodes))
    vel = np.zeros_like(y)
    pbest, pcost = y.copy(), np.full(n_particles, np.inf)
    gbest = np.zeros(cfg.nodes)  # the straight line S→E
    gcost = float(cost_fn(gbest[None, :])[0][0])
    history = []
    for _ in range(cfg.generations):
        cost, _ = cost_fn(y)
        better = cost < pcost
        pbest[better], pcost[better] = y[better], cost[better]
        k = int(np.argmin(pcost))
        if pcost[k] < gcost:
            gbest, gcost = pbest[k].copy(), float(pcost[k])
        history.append(gcost)
        r1, r2 = rng.random(y.shape), rng.random(y.shape)
        vel = inertia * vel + c1 * r1 * (pbest - y) + c2 * r2 * (gbest[None, :] - y)
        vel = np.clip(vel, -vmax, vmax)
        y = np.clip(y + vel, lo, hi)
        inertia *= cfg.damping
    best_cost, violation = cost_fn(gbest[None, :])
    return SwarmResult(
        gbest,
        cost_fn.waypoints(gbest[None, :])[0],
        float(best_cost[0]),
        float(violation[0]),
        history,
    )


@dataclass(slots=True)
class PSOPlanner:
    """:class:`planners.types.Planner` for the PSO baseline (seeded)."""

    seed: int = 0
    spacing: float = 10.0
    config: PSOConfig = field(default_factory=PSOConfig)
    name: str = NAME

    def plan(self, problem: Problem) -> Plan:
        return plan_2d(problem, NAME, "PSO", self._plan_leg)

    def _plan_leg(self, problem: Problem) -> Plan:
        with stopwatch() as elapsed:
            status = endpoint_status(problem)
            if status is not None:
                return failed_plan(NAME, problem, status, elapsed())
            if np.linalg.norm(problem.goal - problem.start) == 0.0:
                nodes = np.stack([problem.start, problem.goal])
                return Plan(NAME, PlanStatus.EXACT, nodes, nodes.copy(), 0.0, elapsed())
            result = optimise(problem, self.config, self.seed)
            info: dict[str, float | int | str] = {
                "cost": result.cost,
                "violation": result.violation,
                "generations": len(result.history),
            }
            if not path_is_valid(result.waypoints, problem):
                plan = failed_plan(NAME, problem, PlanStatus.FAILED, elapsed())
                plan.info.update(info, invalid_length=polyline_length(result.waypoints))
                return plan
            waypoints = insert_waypoints(result.waypoints, self.spacing)
            return Plan(
                NAME,
                PlanStatus.EXACT,
                result.waypoints,
                waypoints,
                polyline_length(waypoints),
                elapsed(),
                info,
            )


def make(options: PlannerOptions) -> PSOPlanner:
    """Registry factory (``options.seed``, ``options.spacing``)."""
    return PSOPlanner(seed=options.seed, spacing=options.spacing)
