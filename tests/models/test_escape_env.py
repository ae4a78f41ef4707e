"""EscapeEnv: Gymnasium conformance, seeding, observation, each reward case, global phase."""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from numpy.typing import ArrayLike, NDArray

from hardware.sim.disks import Disks
from models.escape_env import DIRECTIONS, ENV_ID, EscapeEnv, EscapeEnvConfig

CFG = EscapeEnvConfig()
ZONE_PAD = CFG.robot_radius + CFG.delta  # r_sim - r_i = R + δ = 43 px


def disks(
    pos: Sequence[ArrayLike],
    radius: ArrayLike,
    vel: ArrayLike | None = None,
    static: NDArray[np.bool_] | None = None,
) -> Disks:
    n = len(pos)
    vel = np.zeros((n, 2)) if vel is None else vel
    static = np.zeros(n, dtype=bool) if static is None else static
    return Disks(np.array(pos, float), np.array(vel, float), np.array(radius, float), static)


def test_check_env_passes_without_warnings() -> None:
    env = gym.make(ENV_ID).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert [str(w.message) for w in caught] == []


def test_seeded_rollouts_are_identical() -> None:
    def rollout(seed: int) -> list[tuple[float, ...]]:
        env = EscapeEnv()
        obs, _ = env.reset(seed=seed)
        out = [tuple(obs)]
        rng = np.random.default_rng(7)
        for _ in range(3):
            obs, _ = env.reset() if len(out) > 1 else (obs, None)
            done = False
            while not done:
                obs, r, term, trunc, _ = env.step(int(rng.integers(9)))
                out.append((*obs, r))
                done = term or trunc
        return out

    assert rollout(11) == rollout(11)
    assert rollout(11) != rollout(12)


def test_reset_hands_over_inside_a_zone_without_collision() -> None:
    env = EscapeEnv()
    for seed in range(5):
        obs, info = env.reset(seed=seed)
        assert info["phi"] < 0.0 and info["global_frames"] > 0
        dist = np.linalg.norm(env.disks.pos - env.robot, axis=1)
        assert np.all(dist >= env.disks.radius + CFG.robot_radius)
        assert env.observation_space.contains(obs)


def test_observation_normalisation_order_and_padding() -> None:
    cfg = EscapeEnvConfig(n_dynamic=2, n_static=0)
    env = EscapeEnv(cfg)
    env.reset(seed=0)
    robot = np.array([1000.0, 1000.0])
    # the far big disk is nearer by surface distance than the small one: order by gap
    env.set_state(robot, disks([[1100, 1000], [1000, 1150]], [30, 120], [[4, 0], [0, -8]]))
    obs = env.observation().reshape(4, 4)
    d_max = np.hypot(2000, 2000)
    np.testing.assert_allclose(obs[0], [0, 150 / d_max, 0, -1.0], rtol=1e-6)
    np.testing.assert_allclose(obs[1], [100 / d_max, 0, 0.5, 0], rtol=1e-6)
    assert np.all(obs[2:] == 0.0)


def _inside_static(env: EscapeEnv, gap: float) -> None:
    """One static obstacle (r=40) to the right; robot ``gap`` px inside its zone."""
    env.reset(seed=0)
    centre = np.array([1000.0, 1000.0])
    robot = centre - [40 + ZONE_PAD - gap, 0.0]
    env.set_state(robot, disks([centre], [40], static=np.array([True])))


def test_shaping_reward_inside_zone() -> None:
    env = EscapeEnv(EscapeEnvConfig(n_dynamic=0, n_static=1))
    _inside_static(env, gap=15.0)
    phi0 = env.phi
    _, r, term, trunc, _ = env.step(5)  # a = 5: 180°, straight away from the obstacle
    assert not (term or trunc)
    assert env.phi == pytest.approx(phi0 + 10.0)
    assert r == pytest.approx(1.0 * 10.0 - 0.05)


def test_success_on_first_exit_ends_episode() -> None:
    env = EscapeEnv(EscapeEnvConfig(n_dynamic=0, n_static=1))
    _inside_static(env, gap=5.0)
    _, r, term, trunc, info = env.step(5)
    assert (r, term, trunc, info["is_success"]) == (50.0, True, False, True)


def test_collision_penalty_ends_episode() -> None:
    env = EscapeEnv(EscapeEnvConfig(n_dynamic=1, n_static=0))
    env.reset(seed=0)
    # a dynamic obstacle 70 px away closing at 8 px/frame while the robot drives into it
    env.set_state(np.array([1000.0, 1000.0]), disks([[1070, 1000]], [40], [[-8, 0]]))
    _, r, term, _, info = env.step(1)
    assert (r, term, info["is_success"]) == (-50.0, True, False)


def test_step_limit_truncates() -> None:
    env = EscapeEnv(EscapeEnvConfig(n_dynamic=0, n_static=1, max_steps=3))
    _inside_static(env, gap=15.0)
    rewards = []
    for _ in range(3):
        _, r, term, trunc, _ = env.step(0)
        rewards.append(r)
    assert (term, trunc) == (False, True)
    assert rewards == pytest.approx([-0.05] * 3)


def test_actions_move_at_robot_speed() -> None:
    norms = np.linalg.norm(DIRECTIONS, axis=1)
    np.testing.assert_allclose(norms, [0] + [1] * 8, atol=1e-12)
    env = EscapeEnv(EscapeEnvConfig(n_dynamic=0, n_static=1))
    _inside_static(env, gap=15.0)
    before = env.robot.copy()
    env.step(3)  # 90°: +y in image coordinates
    np.testing.assert_allclose(env.robot - before, [0, 10.0], atol=1e-9)


def test_check_env_passes_with_rgb_array_rendering() -> None:
    env = gym.make(ENV_ID, render_mode="rgb_array").unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert [str(w.message) for w in caught] == []


def test_render_draws_the_robot_obstacles_and_zones_where_they_are() -> None:
    env = EscapeEnv(render_mode="rgb_array", render_size=500)  # 2000 px arena → 0.25 px/px
    env.reset(seed=0)
    env.set_state(np.array([1000.0, 1000.0]), disks([[400.0, 400.0], [1600.0, 1000.0]], [40, 40]))
    image = env.render()
    assert image is not None and image.shape == (500, 500, 3) and image.dtype == np.uint8
    assert tuple(image[250, 250]) == (200, 30, 30)  # the robot, red, at the centre
    assert tuple(image[100, 100]) == (150, 150, 150)  # obstacle 0 at (400, 400) px, grey
    zone_edge = round((400 + 40 + ZONE_PAD) * 0.25)  # its safety-zone ring, right of it
    assert any(tuple(image[100, x]) != (246, 246, 240) for x in range(zone_edge - 1, zone_edge + 2))
    assert tuple(image[250, 10]) == (246, 246, 240)  # empty arena is background
    before = image.copy()
    env.step(1)  # move +x
    after = env.render()
    assert after is not None and not np.array_equal(before, after)


def test_render_is_off_without_a_mode_and_unknown_modes_are_refused() -> None:
    assert EscapeEnv().render() is None
    with pytest.raises(ValueError, match="rgb_array"):
        EscapeEnv(render_mode="human")
