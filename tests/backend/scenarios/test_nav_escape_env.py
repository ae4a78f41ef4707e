"""The navigator-in-the-loop escape env (issue #18 item 2): a Gymnasium env that replays the
closed loop exactly, shows the policy what the navigator would hand its controller, and pays
the paper's rewards on the true state."""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3 import DQN

from backend.batch.train_seeds import TrainEnv
from backend.loop.contract import Controller, NavSettings
from backend.scenarios.episode import run_scenario
from backend.scenarios.nav_escape_env import (
    ENV_ID,
    FAMILIES,
    NavEscapeConfig,
    NavEscapeEnv,
)
from backend.scenarios.perception_model import PerceptionNoise
from backend.scenarios.registry import get_scenario
from backend.scenarios.types import RunConfig
from models.policy import load_policy
from models.presets import PAPER
from models.train import train

TRUTH = NavEscapeConfig(
    families=("open",), randomise=False, latency=(0, 0), noise=PerceptionNoise.off()
)


def test_it_passes_gymnasiums_checker_and_is_registered() -> None:
    check_env(NavEscapeEnv(NavEscapeConfig(families=("straight",))), skip_render_check=True)
    env = gym.make(ENV_ID, config=NavEscapeConfig(families=("open",)))
    obs, info = env.reset(seed=3)
    assert obs.shape == (16,) and info["family"] == "open"


def test_the_policy_drives_the_same_run_as_the_navigators_rl_controller() -> None:
    """With the truth shown and no latency, playing the shipped DQN's greedy action in the env
    moves the robot exactly as ``parkour sim --controller rl`` (its filter off) does."""
    policy = load_policy()
    spec = get_scenario("dense-fixed-target")
    nav = NavSettings(frame_budget_ms=None, rl_filter=False)
    cfg = RunConfig(controller=Controller.RL, nav=nav)
    for seed in (4, 11):
        want = run_scenario(spec, seed, cfg)
        env = NavEscapeEnv(TRUTH)
        obs, _ = env.reset(options={"family": "open", "scene_seed": seed})
        run, escapes = env.run, 0
        assert run is not None
        while env.run is run and not run.over:
            obs, _, term, trunc, _ = env.step(int(np.argmax(policy.q_values(obs))))
            if term or trunc:
                escapes += 1
                if not run.over:
                    obs, _ = env.reset()
        assert escapes > 3, escapes  # the RL controller was in charge of several escapes
        assert run.collided == (not want.collision_free)
        n = len(want.trajectory) if want.collision_free else want.collision_frames[0] + 1
        np.testing.assert_allclose(run.trajectory[:n], want.trajectory[:n], atol=1e-9)
        assert len(run.trajectory) == n


def test_the_rewards_are_the_papers_on_the_true_state() -> None:
    """Without the veto a random policy collides sometimes: −50 ends exactly the episodes in
    which the world counted a collision, +50 exactly the successful hand-backs, and the
    shaping in between is bounded by how far robot and obstacles move in a frame."""
    env = NavEscapeEnv(NavEscapeConfig(families=("open",), safety_filter=False))
    rng = np.random.default_rng(0)
    env.reset(seed=5)
    ends: dict[str, int] = {"collision": 0, "success": 0}
    while min(ends.values()) < 3:
        run = env.run
        assert run is not None
        _, reward, term, trunc, info = env.step(int(rng.integers(9)))
        if term:
            assert (reward == 50.0) == info["is_success"]
            assert (reward == -50.0) == run.collided
            ends["collision" if run.collided else "success"] += 1
        else:
            assert abs(reward + 0.05) < 40.0, reward
            assert not info["is_success"]
        if term or trunc:
            env.reset()


def test_a_seed_replays_and_families_differ() -> None:
    def first(seed: int) -> tuple[np.ndarray, str, int]:
        env = NavEscapeEnv()
        obs, info = env.reset(seed=seed)
        return obs, info["family"], info["frame"]

    a, b = first(21), first(21)
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1:] == b[1:]
    seen = {first(s)[1] for s in range(8)}
    assert len(seen) >= 3, seen  # of six, uniformly


def test_domain_randomisation_varies_the_scene_and_off_is_the_scenario() -> None:
    draw = FAMILIES["open"].draw
    counts = {draw(s, np.random.default_rng([s, 18])).world.obstacles.n for s in range(6)}
    assert len(counts) >= 4, counts
    env = NavEscapeEnv(TRUTH)
    env.reset(options={"family": "open", "scene_seed": 9})
    assert env.run is not None
    expected = get_scenario("dense-fixed-target").scene(9).world.snapshot()
    np.testing.assert_array_equal(env.run.scene.world.obstacles.radius, expected.obstacle_radius)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"families": ("ocean",)}, "unknown scene family"),
        ({"families": ()}, "unknown scene family"),
        ({"latency": (2, 1)}, "latency"),
        ({"latency": (-1, 0)}, "latency"),
    ],
)
def test_a_bad_config_is_refused(changes: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        NavEscapeConfig(**changes)  # type: ignore[arg-type]


def test_it_renders_the_run_and_refuses_a_bad_action() -> None:
    env = NavEscapeEnv(NavEscapeConfig(families=("curved",)), render_mode="rgb_array")
    env.reset(seed=2)
    image = env.render()
    assert env.run is not None and image is not None
    assert image.ndim == 3 and image.shape[2] == 3 and image.dtype == np.uint8
    assert image.std() > 1.0  # a drawn scene, not a blank
    with pytest.raises(ValueError, match="action must be 0..8"):
        env.step(9)
    with pytest.raises(ValueError, match="render_mode"):
        NavEscapeEnv(render_mode="human")


def test_its_snapshots_are_judged_without_the_veto() -> None:
    """Behind the veto every escape succeeds, so the evaluation that picks ``best.npz`` plays
    the policy's own decisions; the paper's env has no veto to take off."""
    for families in (("straight", "blood"), None):
        nav = TrainEnv("nav", families)
        config = nav.eval_kwargs()["config"]
        assert isinstance(config, NavEscapeConfig) and not config.safety_filter
        assert config.families == (families or tuple(FAMILIES))
        trained = nav.env_kwargs().get("config", NavEscapeConfig())
        assert trained.safety_filter
    assert TrainEnv("paper").eval_kwargs() == {}


def test_a_policy_trains_in_it_and_its_record_names_the_env(tmp_path: Path) -> None:
    """A few hundred steps of the DQN recipe in NavEscape-v0 on one family, end to end: the
    learner updates, and eval.csv, summary.json and the weights name the env and family."""
    tiny = replace(PAPER, name="smoke", n_envs=2, buffer_size=2000, batch_size=16,
                   learning_starts=40, train_freq=1, target_update_interval=50,
                   net_arch=(16, 16), eval_every=60, eval_episodes=2)  # fmt: skip
    env = TrainEnv("nav", ("straight",))
    train(tiny, tmp_path, seed=2, steps=120, vec="dummy", progress=False,
          env_id=env.env_id, env_kwargs=env.env_kwargs(),
          eval_kwargs=env.eval_kwargs())  # fmt: skip
    rows = list(csv.DictReader((tmp_path / "eval.csv").read_text().splitlines()))
    assert [r["steps"] for r in rows] == ["60", "120"]
    assert {r["env"] for r in rows} == {ENV_ID}
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["env"] == ENV_ID and "('straight',)" in summary["env_config"]["config"]
    trained, judged = summary["env_config"]["config"], summary["eval_env_config"]["config"]
    assert "safety_filter=True" in trained and "safety_filter=False" in judged
    assert "('straight',)" in judged
    net = load_policy(tmp_path / "final.npz")
    assert net.meta["env"] == ENV_ID and net.meta["steps"] == 120
    model = DQN.load(tmp_path / "final_model.zip", device="cpu")
    assert model._n_updates > 0
