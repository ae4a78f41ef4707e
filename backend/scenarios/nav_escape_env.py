"""``VascularParkour/NavEscape-v0``: the escape policy's Gymnasium env with the navigator in the
loop (issue #18 item 2), where the paper's env (:mod:`models.escape_env`) has none.

A closed-loop oracle run (:class:`backend.scenarios.episode.OracleDriver`) of a scene drawn
from a family (:data:`FAMILIES`) goes frame by frame: the world's true state passes through
the camera pipeline's error model (:mod:`backend.scenarios.perception_model`: noise, missed
and false detections, one to three frames of latency) to the product navigator (AGP, the
collision veto and the product's settings, without a CPU budget so that a seed replays
exactly).  While AGP steers, frames are fast-forwarded inside :meth:`NavEscapeEnv.reset` and
:meth:`NavEscapeEnv.step`.  When the navigator asks its escape controller
(:meth:`planners.navigation.navigator.Navigator.escape_query`: the same trigger, the arrow
tip's, and the same border zones), the agent sees the paper's 16-dim observation of exactly
those inputs, in the normalisation :class:`models.rl_controller.RLEscapeController` uses, and
its action is what the controller answers.

An episode is one escape, as in the paper's env: it ends when the navigator hands back to
AGP (success), on a collision, or after ``max_steps`` agent steps (truncated).  The next
:meth:`reset` without a seed goes on with the same run, fast-forwarding to the next escape; a
seed, or the end of the run (arrival, a collision, its frame budget), draws a new scene.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from backend.loop.contract import Controller, NavSettings
from backend.scenarios.episode import OracleDriver
from backend.scenarios.perception_model import PerceptionModel, PerceptionNoise
from backend.scenarios.registry import ScenarioSpec, get_scenario
from backend.scenarios.types import RunConfig
from hardware.sim.scenes import Scene, blood, open_field, rectangles, vascular_phantom
from hardware.sim.world import WorldSnapshot
from models.escape_env import VEL_OBS_BOUND, EscapeEnvConfig
from models.rl_controller import action_decision, policy_input
from planners.escape.types import EscapeDecision, FloatArray
from planners.navigation.handoff import EscapeQuery
from planners.navigation.types import NavDecision, NavObservation

ENV_ID = "VascularParkour/NavEscape-v0"

Draw = Callable[[int, np.random.Generator], Scene]


@dataclass(frozen=True, slots=True)
class Family:
    """A family of scenes: ``scenario``'s navigation settings (AGP α, γ, wall grid, frame
    budget) and its scene builder, or ``draw(seed, rng)``, the same builder with obstacle
    counts, sizes and speeds and the robot's speed drawn from ``rng`` (domain randomisation)."""

    name: str
    scenario: str
    draw: Draw
    help: str


def _open(seed: int, rng: np.random.Generator) -> Scene:
    lo_r, lo_v = rng.uniform(15.0, 35.0), rng.uniform(1.0, 6.0)
    common = float(rng.uniform(0.0, 2.0 * np.pi)) if rng.random() < 0.25 else None
    return open_field(
        seed,
        name="open",
        n_dynamic=int(rng.integers(20, 71)),
        n_static=int(rng.integers(0, 11)),
        radius_range=(lo_r, lo_r + rng.uniform(10.0, 30.0)),
        speed_range=(lo_v, lo_v + rng.uniform(1.0, 4.0)),
        robot_speed=float(rng.uniform(6.0, 12.0)),
        common_heading=common,
        target_speed=3.0 if rng.random() < 0.25 else 0.0,
    )


def _rectangles(seed: int, rng: np.random.Generator) -> Scene:
    lo_l, lo_v = rng.uniform(40.0, 70.0), rng.uniform(1.0, 6.0)
    return rectangles(
        seed,
        n_dynamic=int(rng.integers(20, 61)),
        n_static=int(rng.integers(0, 9)),
        long_range=(lo_l, lo_l + rng.uniform(30.0, 70.0)),
        speed_range=(lo_v, lo_v + rng.uniform(1.0, 4.0)),
        robot_speed=float(rng.uniform(6.0, 12.0)),
    )


def _phantom(phantom: str) -> Draw:
    def draw(seed: int, rng: np.random.Generator) -> Scene:
        moving = phantom == "straight" and rng.random() < 0.25
        return vascular_phantom(
            seed,
            phantom=phantom,
            name=phantom,
            n_dynamic=int(rng.integers(12, 37)),
            n_static=int(rng.integers(2, 11)),
            obstacle_radius=float(rng.uniform(7.0, 13.0)),
            mean_flow=float(rng.uniform(1.0, 3.0)),
            upstream_speed=float(rng.uniform(2.0, 4.0)),
            downstream_speed=float(rng.uniform(4.0, 6.0)),
            target_speed=1.0 if moving else 0.0,
        )

    return draw


def _blood(seed: int, rng: np.random.Generator) -> Scene:
    return blood(seed, flow_ul_min=float(rng.uniform(2.0, 7.0)), n_cells=int(rng.integers(80, 201)))


#: The scene families by name: the open arena (Fig. 6A/E, S6, S7A/B: dense, sparse, static,
#: common direction, moving target), rectangles (Fig. S9B), the three phantoms with their
#: centreline Poiseuille flow (Fig. 6F, S7C–E) and red blood cells in the chip's Poiseuille
#: channel (Fig. 7H).
FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (
        Family("open", "dense-fixed-target", _open, "open arena, disks"),
        Family("rectangles", "rectangles", _rectangles, "open arena, rectangles"),
        Family("bifurcation", "vascular-phantom", _phantom("bifurcation"), "phantom, flow"),
        Family("straight", "straight-phantom", _phantom("straight"), "phantom, flow"),
        Family("curved", "curved-phantom", _phantom("curved"), "phantom, flow"),
        Family("blood", "blood", _blood, "chip channel, red blood cells, Poiseuille flow"),
    )
}


@dataclass(frozen=True, slots=True)
class NavEscapeConfig:
    """``families`` drawn from uniformly; ``randomise`` off builds each family's scenario as
    ``parkour sim`` does; ``latency`` (lo, hi) [frames] drawn per run; ``noise`` the
    pipeline's error figures (:class:`PerceptionNoise`; ``PerceptionNoise.off()`` for the
    truth); ``safety_filter`` the navigator's collision veto; the reward is the paper's
    (Table 2: ``escape``'s shaping, time penalty, collision and success rewards)."""

    families: tuple[str, ...] = tuple(FAMILIES)
    randomise: bool = True
    latency: tuple[int, int] = (1, 3)
    noise: PerceptionNoise = field(default_factory=PerceptionNoise)
    safety_filter: bool = True
    max_steps: int = 200
    max_scenes: int = 50  # scenes drawn in one reset before it gives up
    escape: EscapeEnvConfig = field(default_factory=EscapeEnvConfig)

    def __post_init__(self) -> None:
        unknown = [f for f in self.families if f not in FAMILIES]
        if unknown or not self.families:
            raise ValueError(f"unknown scene family {unknown or '(none)'}; "
                             f"choose from {', '.join(FAMILIES)}")  # fmt: skip
        lo, hi = self.latency
        if not 0 <= lo <= hi:
            raise ValueError(f"latency must be 0 ≤ lo ≤ hi frames, not {self.latency}")


class AgentEscape:
    """The escape controller the agent plays: the navigator's decision for :attr:`action`,
    set before each step in which the env foresaw that the navigator asks it."""

    def __init__(self) -> None:
        self.action: int | None = None
        self.asked = False  # in the last frame

    def reset(self) -> None:
        """Nothing is held between frames."""

    def step(
        self,
        robot_pos: FloatArray,
        robot_heading: float,
        robot_speed: float,
        obstacle_centres: FloatArray,
        safety_radii: FloatArray,
        obstacle_velocities: FloatArray,
    ) -> EscapeDecision:
        if self.action is None:
            raise RuntimeError("the navigator asked its escape controller unforeseen")
        self.asked = True
        return action_decision(self.action, np.asarray(robot_pos, float), robot_speed)


@dataclass(slots=True)
class _Run:
    """One closed-loop run: its scene, driver, camera model and progress."""

    family: str
    seed: int
    scene: Scene
    spec: ScenarioSpec
    driver: OracleDriver
    camera: PerceptionModel
    snap: WorldSnapshot
    obs: NavObservation  # what the navigator is shown this frame
    frames: int = 0
    over: bool = False
    arrived: bool = False
    collided: bool = False
    escapes: int = 0
    trajectory: list[tuple[float, float]] = field(default_factory=list)


class NavEscapeEnv(gym.Env[NDArray[np.float32], np.int64]):
    """The escape controller's job inside the navigator's closed loop (module docstring).

    ## Action Space
    ``Discrete(9)``: 0 holds (the field off), ``a = 1..8`` rolls at the scene's commanded
    speed v_m along ``(a − 1)·45°`` (image axes); the navigator's collision veto may still
    turn it (``safety_filter``), as in the product.

    ## Observation Space
    ``Box(16,)`` float32, the paper's (:class:`models.escape_env.EscapeEnv`) of the inputs the
    navigator gives its controller: the 4 zones nearest the robot among the perceived
    obstacles, wall cells and border zones, ``predict_frames`` ahead; D_max and v_c,max of
    training (:class:`models.escape_env.EscapeEnvConfig`), whatever the scene's size.

    ## Rewards
    The paper's (Table 2), on the *true* state: ``k_shape(φ_t − φ_{t−1}) − 0.05`` per step
    with φ the robot's clearance to the nearest true zone (r + R + δ, the border and wall
    cells as the navigator counts them); −50 on a collision (the world's: a disk, a rectangle
    or the wall); +50 when the navigator hands back to AGP or the run arrives.

    ## Starting State
    The first frame at which the navigator asks its controller, in the current run or (with a
    seed, or when the run is over) in a new scene: family, scene seed, domain randomisation
    and latency drawn from the env's generator.  ``options`` ``{"family": name, "scene_seed":
    int}`` pick the scene.  A run that ends before its controller is ever asked is followed by
    a drawn scene.

    ## Episode End
    Terminates on a collision or on the hand-back (success); truncates after ``max_steps``
    agent steps.  ``info``: ``is_success``, ``family``, ``scene_seed``, ``frame``, ``phi``.

    ## Version History
    * v0: six families (open, rectangles, bifurcation, straight, curved, blood), the
      pipeline's error figures of 2026-12-18, latency 1–3 frames, the veto on.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self, config: NavEscapeConfig | None = None, render_mode: str | None = None
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            modes = self.metadata["render_modes"]
            raise ValueError(f"render_mode must be None or one of {modes}, not {render_mode!r}")
        self.config = config or NavEscapeConfig()
        self.render_mode = render_mode
        k = self.config.escape.n_nearest
        high = np.tile(np.array([1.0, 1.0, VEL_OBS_BOUND, VEL_OBS_BOUND], np.float32), k)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self.action_space = spaces.Discrete(9)
        self.agent = AgentEscape()
        self.run: _Run | None = None
        self.query: EscapeQuery | None = None
        self.phi = 0.0
        self.steps = 0

    # -- runs ------------------------------------------------------------------------------

    def _new_run(self, family: str | None, scene_seed: int | None) -> _Run:
        cfg, rng = self.config, self.np_random
        name = family or cfg.families[int(rng.integers(len(cfg.families)))]
        if name not in FAMILIES:
            raise ValueError(f"unknown scene family {name!r}; choose from {', '.join(FAMILIES)}")
        seed = int(rng.integers(2**31)) if scene_seed is None else scene_seed
        fam = FAMILIES[name]
        spec = get_scenario(fam.scenario)
        own = np.random.default_rng([seed, 18])
        scene = fam.draw(seed, own) if cfg.randomise else spec.scene(seed)
        run_cfg = RunConfig(
            controller=Controller.RL,
            safety_filter=cfg.safety_filter,
            nav=NavSettings(frame_budget_ms=None),
        )
        driver = OracleDriver(scene, spec, run_cfg, escape=self.agent)
        snap = scene.world.snapshot()
        lo, hi = cfg.latency
        camera = PerceptionModel(own, cfg.noise, int(own.integers(lo, hi + 1)))
        run = _Run(name, seed, scene, spec, driver, camera, snap, driver.observe(camera(snap)))
        run.trajectory.append((float(snap.robot_pos[0]), float(snap.robot_pos[1])))
        return run

    def _frame(self, run: _Run, action: int | None) -> int:
        """One frame of the run with the agent's ``action`` (None: the navigator must not ask
        it); the world's new collisions."""
        self.agent.action, self.agent.asked = action, False
        step = run.driver.act_on(run.snap, run.obs, 0.0)
        if action is not None and not self.agent.asked and not step.finished:
            raise RuntimeError("the navigator did not ask the escape controller it was foreseen to")
        before = run.snap.collisions + run.snap.wall_collisions
        if step.finished:
            run.over = run.arrived = True
            return 0
        world = run.scene.world
        world.apply(step.command)
        run.snap = snap = world.step()
        run.frames += 1
        run.trajectory.append((float(snap.robot_pos[0]), float(snap.robot_pos[1])))
        hits = snap.collisions + snap.wall_collisions - before
        if hits:
            run.over = run.collided = True
        elif run.frames >= run.spec.max_frames:
            run.over = True
        else:
            run.obs = run.driver.observe(run.camera(snap))
        return int(hits)

    def _true_phi(self, run: _Run) -> float:
        """The robot's clearance to the nearest true zone [px] (the border counted when the
        navigator counts it)."""
        k = min(run.driver.navigator.target_index, len(run.scene.speeds_px) - 1)
        obs = run.driver.observer.observe(run.snap, run.scene.speeds_px[k])  # the truth
        if run.driver.navigator.config.wall_zones:
            obs = obs.with_walls()
        return float(obs.clearances().min()) if len(obs.radii) else float("inf")

    def _next_escape(self, run: _Run) -> EscapeQuery | None:
        """Fast-forward the run (AGP steering) to the next frame its controller is asked."""
        while not run.over:
            query = run.driver.navigator.escape_query(run.obs)
            if query is not None:
                return query
            self._frame(run, None)
        return None

    # -- gym API ---------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        opts = options or {}
        fresh = seed is not None or "family" in opts or "scene_seed" in opts
        family, scene_seed = opts.get("family"), opts.get("scene_seed")
        for _ in range(self.config.max_scenes):
            if fresh or self.run is None or self.run.over:
                self.run = self._new_run(family, scene_seed)
                fresh, family, scene_seed = False, None, None
            self.query = self._next_escape(self.run)
            if self.query is not None:
                break
        else:
            raise RuntimeError(f"no escape in {self.config.max_scenes} scenes")
        self.run.escapes += 1
        self.steps = 0
        self.phi = self._true_phi(self.run)
        return self._observation(), self._info(False)

    def step(
        self, action: np.int64 | int
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        run, cfg = self.run, self.config.escape
        if run is None or self.query is None:
            raise RuntimeError("step() before reset(), or after the episode ended")
        a = int(action)
        if not 0 <= a < 9:
            raise ValueError(f"action must be 0..8, not {a}")
        hits = self._frame(run, a)
        self.steps += 1
        phi_prev = self.phi
        self.phi = self._true_phi(run)
        success = False
        self.query = None if run.over else run.driver.navigator.escape_query(run.obs)
        if hits:
            reward, terminated = cfg.collision_penalty, True
        elif run.arrived or (not run.over and self.query is None):
            reward, terminated, success = cfg.success_reward, True, True
        else:  # still escaping, or the run's frames ran out (truncated below)
            reward, terminated = cfg.k_shape * (self.phi - phi_prev) - cfg.time_penalty, False
        truncated = not terminated and (run.over or self.steps >= self.config.max_steps)
        if terminated or truncated:
            self.query = None
        return self._observation(), float(reward), terminated, truncated, self._info(success)

    def _observation(self) -> NDArray[np.float32]:
        """The policy's input for this frame's query (zeros once the episode is over)."""
        q = self.query
        if q is None:
            return np.zeros(4 * self.config.escape.n_nearest, np.float32)
        a = q.ahead
        return policy_input(self.config.escape, a.robot, a.centers, a.radii, a.velocities)

    def _info(self, success: bool) -> dict[str, Any]:
        run = self.run
        assert run is not None
        return {"is_success": success, "family": run.family, "scene_seed": run.seed,
                "frame": run.frames, "phi": self.phi}  # fmt: skip

    def render(self) -> NDArray[np.uint8] | None:
        """The run's current frame, drawn as ``parkour sim --video`` draws it (RGB)."""
        if self.render_mode != "rgb_array" or self.run is None:
            return None
        from backend.scenarios.overlay import draw_oracle

        run = self.run
        nav = run.driver.navigator
        decision = NavDecision(nav.mode, nav.heading, None, None, nav.target_index, nav.last_plan)
        bgr = draw_oracle(run.scene, run.snap, decision)
        return np.ascontiguousarray(bgr[..., ::-1])


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="backend.scenarios.nav_escape_env:NavEscapeEnv")
