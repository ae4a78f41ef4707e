"""Runtime inference: numpy MLP == SB3 greedy actions; safe loading; RL controller."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import DQN

from models.derived import DERIVED_DIM, derive
from models.escape_env import EscapeEnv, EscapeEnvConfig
from models.policy import NAMED, PAPER_RECIPE, QMLP, SHIPPED, load_policy, save_weights
from models.presets import STRONG
from models.rl_controller import RLEscapeController
from models.train import export_npz, policy_kwargs_for
from planners.escape.types import EscapeCase


@pytest.fixture(scope="module")
def sb3_model() -> DQN:
    return DQN(
        "MlpPolicy",
        EscapeEnv(),
        buffer_size=100,
        policy_kwargs={"net_arch": [512, 256]},
        seed=3,
        device="cpu",
    )


def test_numpy_inference_equals_sb3_predict(sb3_model: DQN, tmp_path: Path) -> None:
    export_npz(sb3_model, tmp_path / "w.npz", {"preset": "test"})
    net = load_policy(tmp_path / "w.npz")
    obs = np.stack([sb3_model.observation_space.sample() for _ in range(2000)])
    expected, _ = sb3_model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(net.act_batch(obs), expected)
    assert [net.act(o) for o in obs[:50]] == list(expected[:50])
    assert net.meta["preset"] == "test" and (net.n_inputs, net.n_actions) == (16, 9)


def test_numpy_inference_equals_sb3_with_input_scale(tmp_path: Path) -> None:
    model = DQN(
        "MlpPolicy",
        EscapeEnv(),
        buffer_size=100,
        policy_kwargs=policy_kwargs_for(STRONG),
        seed=4,
        device="cpu",
    )
    export_npz(model, tmp_path / "s.npz", {"preset": "strong"})
    net = load_policy(tmp_path / "s.npz")
    rng = np.random.default_rng(2)
    obs = np.stack([model.observation_space.sample() for _ in range(1000)])
    obs[:500, :] *= rng.uniform(0.01, 0.1, size=(500, 1)).astype(np.float32)  # realistic Δ/D_max
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(net.act_batch(obs), expected)


def test_loading_rejects_pickled_objects(tmp_path: Path) -> None:
    path = tmp_path / "evil.npz"
    w = np.zeros((9, 16), np.float32)
    np.savez(path, W0=np.array([w], dtype=object), b0=np.zeros(9, np.float32))
    with pytest.raises(ValueError):
        load_policy(path)


def test_save_load_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    ws = [rng.normal(size=(8, 16)).astype(np.float32), rng.normal(size=(9, 8)).astype(np.float32)]
    bs = [rng.normal(size=8).astype(np.float32), rng.normal(size=9).astype(np.float32)]
    save_weights(tmp_path / "p.npz", ws, bs, {"k": 1})
    net = load_policy(tmp_path / "p.npz")
    x = rng.normal(size=16).astype(np.float32)
    expected = np.maximum(x @ ws[0].T + bs[0], 0) @ ws[1].T + bs[1]
    np.testing.assert_allclose(net.q_values(x), expected, rtol=1e-5)


def _constant_policy(best: int) -> QMLP:
    """A 1-layer 'network' preferring ``best``, then actions 1..8 in order, 'stay' last."""
    q = -np.arange(9, dtype=np.float32)
    q[0], q[best] = -100.0, 100.0
    return QMLP([np.zeros((9, 16), np.float32)], [q], {})


def test_rl_controller_overrides_an_unsafe_greedy_action() -> None:
    cfg = EscapeEnvConfig()
    ctrl = RLEscapeController(_constant_policy(1), cfg)  # greedy: move +x
    m = np.array([500.0, 500.0])
    c = np.array([[540.0, 500.0]])  # obstacle r=10 ahead: r + R = 35, r_sim = 53
    dec = ctrl.step(m, 0.0, 10.0, c, np.array([10.0 + 25 + cfg.delta]), np.zeros((1, 2)))
    # a=1 (0°) and a=2 (45°) would touch it; a=3 (90°) is the best safe action
    assert ctrl.last_action == 3 and dec.case is EscapeCase.RL
    assert dec.direction is not None
    np.testing.assert_allclose(dec.direction, np.array([0.0, 1.0]), atol=1e-12)
    clear = ctrl.step(m, 0.0, 10.0, c + [200, 0], np.array([53.0]), np.zeros((1, 2)))
    assert clear.direction is not None
    assert ctrl.last_action == 1 and np.allclose(clear.direction, [1.0, 0.0])


def test_rl_controller_reports_its_q_values_and_the_actions_its_filter_vetoed() -> None:
    cfg = EscapeEnvConfig()
    net = _constant_policy(1)
    ctrl = RLEscapeController(net, cfg)
    m = np.array([500.0, 500.0])
    c = np.array([[540.0, 500.0]])  # r + R = 35 px ahead at 40 px: 0°, 45° and 315° touch it
    dec = ctrl.step(m, 0.0, 10.0, c, np.array([10.0 + 25 + cfg.delta]), np.zeros((1, 2)))
    assert dec.vetoed == (1, 2, 8)
    assert dec.q_values is not None and len(dec.q_values) == 9
    np.testing.assert_allclose(dec.q_values, net.q_values(np.zeros(16, np.float32)), atol=1e-4)
    free = ctrl.step(m, 0.0, 10.0, c + [200, 0], np.array([53.0]), np.zeros((1, 2)))
    assert free.vetoed == () and free.q_values == dec.q_values
    unfiltered = RLEscapeController(net, cfg, collision_filter=False)
    raw = unfiltered.step(m, 0.0, 10.0, c, np.array([53.0]), np.zeros((1, 2)))
    assert raw.vetoed == () and raw.direction is not None and np.allclose(raw.direction, [1, 0])


def test_rl_controller_holds_when_no_action_is_safe() -> None:
    cfg = EscapeEnvConfig()
    ctrl = RLEscapeController(_constant_policy(3), cfg)
    m = np.array([500.0, 500.0])
    ang = np.arange(8) * np.pi / 4
    ring = m + 62.0 * np.stack([np.cos(ang), np.sin(ang)], 1)  # 8 obstacles closing in
    vel = (m - ring) / 62.0 * 8.0
    radii = np.full(8, 30.0 + 25 + cfg.delta)
    dec = ctrl.step(m, 0.0, 10.0, ring, radii, vel)
    assert dec.hold and dec.case is EscapeCase.HOLD and ctrl.last_action == 0
    assert dec.vetoed == tuple(range(9)) and dec.q_values is not None  # what it weighed


def test_shipped_weights_load() -> None:
    net = load_policy(SHIPPED)
    assert (net.n_inputs, net.n_actions) == (16, 9)
    assert {"preset", "seed", "steps"} <= set(net.meta)


def test_the_paper_recipe_weights_say_what_trained_them() -> None:
    net = load_policy(PAPER_RECIPE)
    assert (net.n_inputs, net.n_actions) == (16, 9) and net.input_scale is None
    assert net.meta["preset"] == "paper" and net.meta["features"] == "plain"
    assert net.meta["env"] == "VascularParkour/Escape-v0"
    assert net.meta["total_steps"] == 1_000_000
    assert NAMED == {"shipped": SHIPPED, "paper": PAPER_RECIPE}


def test_numpy_inference_equals_sb3_with_derived_features(tmp_path: Path) -> None:
    preset = replace(STRONG, derived_features=True)
    model = DQN(
        "MlpPolicy",
        EscapeEnv(),
        buffer_size=100,
        policy_kwargs=policy_kwargs_for(preset),
        seed=5,
        device="cpu",
    )
    export_npz(model, tmp_path / "d.npz", {"preset": "d", "features": "derived"})
    net = load_policy(tmp_path / "d.npz")
    assert net.derived and net.n_inputs == 16 and net.weights[0].shape[0] == DERIVED_DIM
    rng = np.random.default_rng(3)
    obs = np.stack([model.observation_space.sample() for _ in range(1000)])
    obs[:500, :] *= rng.uniform(0.01, 0.1, size=(500, 1)).astype(np.float32)
    obs[:100, 8:] = 0.0  # padded rows
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(net.act_batch(obs), expected)


def test_derived_features_values() -> None:
    x = np.zeros(16, np.float32)
    x[:4] = [3.0, 4.0, 1.0, 0.0]  # Δ = (3, 4), v = (1, 0)
    f = derive(x)
    assert f.shape == (DERIVED_DIM,) and np.array_equal(f[:16], x)
    np.testing.assert_allclose(f[16:20], [5.0, 0, 0, 0], atol=1e-6)
    np.testing.assert_allclose(f[20:24], [0.6, 0, 0, 0], atol=1e-6)  # v·Δ/‖Δ‖
    np.testing.assert_allclose(f[24:28], [-0.8, 0, 0, 0], atol=1e-6)  # v × Δ/‖Δ‖
