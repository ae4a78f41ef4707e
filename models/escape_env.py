"""Gymnasium env of the paper's RL local escape controller (Tables 1 and 2, Algorithm 5).

The global phase (straight motion from the arena centre along one of 8 compass directions,
outside every safety zone) is fast-forwarded *inside* :meth:`EscapeEnv.reset` and
:meth:`EscapeEnv.step`, so the agent only ever acts inside a safety zone and a learner never
sees (nor stores) a global-phase transition: the paper's ``ignore_transition`` made structural.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from hardware.sim.disks import Disks, random_disks, step_disks
from models.escape_render import draw_escape

FloatArray = NDArray[np.float64]

#: Action a -> unit direction d_a (a = 0 is "stay"); a = 1..8 at 0°, 45°, ..., 315°.
_ANGLES = np.arange(8) * (np.pi / 4.0)
DIRECTIONS: FloatArray = np.vstack([[0.0, 0.0], np.stack([np.cos(_ANGLES), np.sin(_ANGLES)], 1)])
GLOBAL_MAX_FRACTION = 0.5  # coarser disk substeps while no zone is near (speed only)
VEL_OBS_BOUND = 3.0  # normalised velocities are clipped to ±this (elastic hits can speed up)


def build_observation(
    robot: FloatArray,
    centres: FloatArray,
    radii: FloatArray,
    velocities: FloatArray,
    d_max: float,
    v_c_max: float,
    k: int = 4,
) -> NDArray[np.float32]:
    """Paper's o ∈ R^(4k): per nearest obstacle [Δx/D_max, Δy/D_max, v_x/v_c,max, v_y/v_c,max].

    Obstacles are ranked by surface distance ‖c_i − m‖ − r_i (``radii`` may be physical or
    safety radii: a constant offset keeps the order); missing rows stay zero.
    """
    obs = np.zeros((k, 4), dtype=np.float32)
    n = len(centres)
    if n == 0:
        return obs.reshape(-1)
    rel = centres - robot
    gap = np.sqrt(np.einsum("ij,ij->i", rel, rel)) - radii
    idx = np.argpartition(gap, k - 1)[:k] if n > k else np.arange(n)
    idx = idx[np.argsort(gap[idx], kind="stable")]
    m = len(idx)
    obs[:m, :2] = rel[idx] / d_max
    obs[:m, 2:] = np.clip(velocities[idx] / v_c_max, -VEL_OBS_BOUND, VEL_OBS_BOUND)
    return obs.reshape(-1)


@dataclass(frozen=True, slots=True)
class EscapeEnvConfig:
    """Arena (Table 1) and reward (Table 2) parameters; lengths [px], speeds [px/frame]."""

    width: float = 2000.0
    height: float = 2000.0
    robot_radius: float = 25.0
    robot_speed: float = 10.0
    n_dynamic: int = 50
    n_static: int = 5
    radius_range: tuple[float, float] = (25.0, 50.0)
    speed_range: tuple[float, float] = (4.0, 8.0)
    n_directions: int = 8
    k_shape: float = 1.0
    time_penalty: float = 0.05
    collision_penalty: float = -50.0
    success_reward: float = 50.0
    max_steps: int = 200  # local (agent) steps before truncation
    max_global_frames: int = 400  # global-phase frames before the scene is redrawn
    n_nearest: int = 4

    @property
    def v_c_max(self) -> float:
        """Nominal fastest obstacle speed v_c,max [px/frame] (upper end of Table 1's range)."""
        return float(self.speed_range[1])

    @property
    def delta(self) -> float:
        """Safety buffer δ = v_m + v_c,max [px]."""
        return self.robot_speed + self.v_c_max

    @property
    def d_max(self) -> float:
        """Observation scale D_max = √(W² + H²) [px]."""
        return float(np.hypot(self.width, self.height))


class EscapeEnv(gym.Env[NDArray[np.float32], np.int64]):
    """Local escape among moving disks: leave every safety zone without touching an obstacle.

    ## Action Space
    ``Discrete(9)``: 0 stays, ``a = 1..8`` moves ``v_m`` [px/frame] along ``(a − 1)·45°``
    (image coordinates, x right, y down).

    ## Observation Space
    ``Box(16,)`` float32: for the 4 obstacles nearest the robot (by surface distance, nearest
    first) ``[Δx/D_max, Δy/D_max, v_x/v_c,max, v_y/v_c,max]`` with ``Δ = c_i − m`` and
    ``D_max = √(W² + H²)``; velocities clipped to ±3; zero rows pad fewer than 4 obstacles.

    ## Rewards
    With ``φ_t = min_i(‖m_t − c_i‖ − r_i^sim)`` and ``r_i^sim = r_i + R + δ``,
    ``δ = v_m + v_c,max``: ``k_shape(φ_t − φ_{t−1}) − δ_t`` while inside a zone (φ_t < 0);
    ``R_collision = −50`` when ``‖m_t − c_i‖ < r_i + R``; ``R_success = +50`` on the first exit
    from all zones (φ_{t−1} < 0 ≤ φ_t). Global-phase frames carry no reward.

    ## Starting State
    The robot starts at the arena centre (kept clear of obstacles) heading along one of 8
    compass directions; the env moves it straight at ``v_m`` (obstacles moving too) until it
    first enters a safety zone, and returns that observation. A scene whose global phase
    leaves the arena, collides, or lasts ``max_global_frames`` is redrawn.

    ## Episode End
    Terminates on collision or on success (first exit from all zones: the episode ends
    there, as the controller hands back to the global planner). Truncates after
    ``max_steps`` agent steps.

    ## Arguments
    ``config``: :class:`EscapeEnvConfig` (Tables 1 and 2 by default).
    ``render_mode``: ``None`` or ``"rgb_array"``: :meth:`render` returns the arena as an RGB
    image (Movie S4(ii); :func:`models.escape_render.draw_escape`), ``render_size`` [px] on
    its longer side.

    ## Version History
    * v0: the paper's env (Tables 1 and 2, Algorithm 5): 16-dim observation of the 4 nearest
      obstacles, 9 actions, the shaped reward above; ``rgb_array`` rendering added without
      changing the dynamics, the observation or the reward.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        config: EscapeEnvConfig | None = None,
        render_mode: str | None = None,
        render_size: int = 512,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            modes = self.metadata["render_modes"]
            raise ValueError(f"render_mode must be None or one of {modes}, not {render_mode!r}")
        self.config = cfg = config or EscapeEnvConfig()
        self.render_mode = render_mode
        self.render_size = render_size
        k = cfg.n_nearest
        high = np.tile(np.array([1.0, 1.0, VEL_OBS_BOUND, VEL_OBS_BOUND], np.float32), k)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self.action_space = spaces.Discrete(9)
        self._bounds = (cfg.width, cfg.height)
        self._steps_vec = DIRECTIONS * cfg.robot_speed
        self.disks = Disks.empty()
        self.robot = np.array([cfg.width / 2.0, cfg.height / 2.0])
        self.heading = DIRECTIONS[1].copy()
        self.phi = 0.0
        self.steps = 0
        self.global_frames = 0

    # ------------------------------------------------------------------ geometry
    def safety_radii(self) -> FloatArray:
        """r_i^sim = r_i + R + δ [px]."""
        return self.disks.radius + (self.config.robot_radius + self.config.delta)

    def _distances(self) -> FloatArray:
        diff = self.disks.pos - self.robot
        return np.sqrt(np.einsum("ij,ij->i", diff, diff))

    def _phi(self, dist: FloatArray) -> float:
        if dist.size == 0:
            return float("inf")
        return float(np.min(dist - self.safety_radii()))

    def _collided(self, dist: FloatArray) -> bool:
        return bool(np.any(dist < self.disks.radius + self.config.robot_radius))

    def observation(self) -> NDArray[np.float32]:
        """The 16-dim observation of the current state (see class docstring)."""
        cfg = self.config
        d = self.disks
        return build_observation(
            self.robot, d.pos, d.radius, d.vel, cfg.d_max, cfg.v_c_max, cfg.n_nearest
        )

    # ------------------------------------------------------------------ dynamics
    def _advance(self, move: FloatArray) -> FloatArray:
        """Move the robot by ``move`` [px] (kept inside the arena), then the obstacles."""
        cfg = self.config
        r = cfg.robot_radius
        self.robot += move
        np.clip(self.robot, (r, r), (cfg.width - r, cfg.height - r), out=self.robot)
        step_disks(self.disks, self._bounds)
        return self._distances()

    def _new_scene(self) -> None:
        cfg = self.config
        centre = (cfg.width / 2.0, cfg.height / 2.0)
        clear = cfg.robot_radius + cfg.delta + 1.0
        self.disks = random_disks(
            self.np_random,
            cfg.n_dynamic,
            cfg.n_static,
            cfg.radius_range,
            cfg.speed_range,
            self._bounds,
            n_directions=cfg.n_directions,
            keep_clear=[(centre[0], centre[1], clear)],
        )
        self.robot = np.array(centre, dtype=np.float64)
        self.heading = DIRECTIONS[1 + int(self.np_random.integers(8))].copy()

    def _global_phase(self) -> bool:
        """Fast-forward straight motion until the robot enters a zone; False if it failed.

        While the clearance φ exceeds k·(v_m + 2·v_top) no zone can be entered within k
        frames (v_top = fastest obstacle now; the factor 2 covers speed-ups by elastic
        hits), so those k frames are advanced in one ``step_disks(dt=k)`` call (k ≤ 8) with
        substeps of ≤ ½ r_min (still tunnelling-free: relative motion per substep < r_i + r_j).
        """
        cfg = self.config
        dist = self._distances()
        phi = self._phi(dist)
        self.global_frames = 0
        while phi >= 0.0:
            if self.global_frames >= cfg.max_global_frames:
                return False
            k = self._jump(phi)
            nxt = self.robot + self.heading * (cfg.robot_speed * k)
            r = cfg.robot_radius
            if not (r <= nxt[0] <= cfg.width - r and r <= nxt[1] <= cfg.height - r):
                return False
            self.robot = nxt
            step_disks(self.disks, self._bounds, dt=float(k), max_fraction=GLOBAL_MAX_FRACTION)
            dist = self._distances()
            phi = self._phi(dist)
            self.global_frames += k
            if self._collided(dist):
                return False
        self.phi = phi
        return True

    def _jump(self, phi: float) -> int:
        """Frames that can be skipped at clearance ``phi`` [px] without entering a zone."""
        vel = self.disks.vel
        v_top = float(np.sqrt(np.max(np.einsum("ij,ij->i", vel, vel)))) if len(vel) else 0.0
        return int(np.clip(phi // (self.config.robot_speed + 2.0 * v_top), 1, 8))

    def set_state(self, robot: FloatArray, disks: Disks, heading: int = 1) -> None:
        """Place the robot and obstacles directly (tests, demos); resets the step count."""
        self.robot = np.asarray(robot, dtype=np.float64).copy()
        self.disks = disks
        self.heading = DIRECTIONS[heading].copy()
        self.phi = self._phi(self._distances())
        self.steps = 0

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        for _ in range(1000):
            self._new_scene()
            if self._global_phase():
                break
        else:  # pragma: no cover - only for absurd configurations
            raise RuntimeError("no scene reached a safety zone; check the configuration")
        self.steps = 0
        return self.observation(), self._info(False)

    def step(
        self, action: np.int64 | int
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        cfg = self.config
        a = int(action)
        if a != 0:
            self.heading = DIRECTIONS[a].copy()
        dist = self._advance(self._steps_vec[a])
        self.steps += 1
        phi_prev, phi = self.phi, self._phi(dist)
        self.phi = phi
        success = False
        if self._collided(dist):
            reward, terminated = cfg.collision_penalty, True
        elif phi >= 0.0:
            reward, terminated, success = cfg.success_reward, True, True
        else:
            reward, terminated = cfg.k_shape * (phi - phi_prev) - cfg.time_penalty, False
        truncated = not terminated and self.steps >= cfg.max_steps
        return self.observation(), float(reward), terminated, truncated, self._info(success)

    def render(self) -> NDArray[np.uint8] | None:
        """The current state as an RGB image (``render_mode="rgb_array"``), else ``None``."""
        if self.render_mode != "rgb_array":
            return None
        cfg = self.config
        return draw_escape(
            self.robot, self.heading, self.disks, self.safety_radii(), cfg.robot_radius,
            self._bounds, self.render_size,
        )  # fmt: skip

    def _info(self, success: bool) -> dict[str, Any]:
        return {"phi": self.phi, "is_success": success, "global_frames": self.global_frames}


ENV_ID = "VascularParkour/Escape-v0"
if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="models.escape_env:EscapeEnv")
