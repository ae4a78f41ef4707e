"""Training pipeline: smoke run end to end; no global-phase transition reaches the buffer."""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray
from stable_baselines3 import DQN
from stable_baselines3.common.vec_env import DummyVecEnv

from models.escape_env import EscapeEnv
from models.policy import load_policy
from models.presets import PAPER, PRESETS
from models.train import train


class RecordingEnv(EscapeEnv):
    """EscapeEnv that remembers φ of every observation it hands out."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: dict[bytes, float] = {}
        self.agent_steps = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        obs, info = super().reset(seed=seed, options=options)
        self.seen[obs.tobytes()] = self.phi
        return obs, info

    def step(
        self, action: np.int64 | int
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        out = super().step(action)
        self.agent_steps += 1
        if not (out[2] or out[3]):
            self.seen[out[0].tobytes()] = self.phi
        return out


def _returning(env: RecordingEnv) -> Callable[[], RecordingEnv]:
    """An env factory for DummyVecEnv that hands back this very instance."""
    return lambda: env


def test_global_phase_never_reaches_replay_buffer() -> None:
    envs = [RecordingEnv() for _ in range(2)]
    vec = DummyVecEnv([_returning(e) for e in envs])
    vec.seed(5)
    model = DQN("MlpPolicy", vec, buffer_size=2000, learning_starts=10**6, seed=5, device="cpu")
    model.learn(total_timesteps=150)
    buf = model.replay_buffer
    assert buf is not None
    stored = buf.observations[: buf.pos]  # (pos, n_envs, 16)
    assert buf.pos * 2 == sum(e.agent_steps for e in envs)  # one stored transition per action
    for k, env in enumerate(envs):
        for obs in stored[:, k]:
            assert env.seen[obs.astype(np.float32).tobytes()] < 0.0  # acted inside a zone
    for a in range(2):
        nxt = buf.next_observations[: buf.pos, a]
        live = ~buf.dones[: buf.pos, a].astype(bool)
        assert all(envs[a].seen[o.astype(np.float32).tobytes()] < 0.0 for o in nxt[live])


def test_smoke_training_saves_loads_and_predicts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tiny = replace(
        PAPER,
        name="smoke",
        n_envs=2,
        buffer_size=5000,
        batch_size=32,
        learning_starts=100,
        train_freq=1,
        target_update_interval=200,
        net_arch=(32, 32),
        eval_every=200,
        eval_episodes=3,
        double_q=True,
        position_scale_px=100.0,
        derived_features=True,
    )
    result = train(tiny, tmp_path, seed=1, steps=400, vec="dummy", progress=True)
    bar = capsys.readouterr().err.replace("\r", "\n").splitlines()[-1]
    assert "400/400" in bar and "success" in bar and "(best" in bar  # the last evaluation
    for name in ("best.npz", "final.npz", "final_model.zip", "eval.csv", "learning_curve.png"):
        assert (tmp_path / name).stat().st_size > 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["steps"] == 400 and summary["wall_time_s"] == result.wall_time_s > 0
    rows = list(csv.DictReader((tmp_path / "eval.csv").read_text().splitlines()))
    assert [r["steps"] for r in rows] == ["200", "400"]
    assert {(r["env"], r["recipe"]) for r in rows} == {("VascularParkour/Escape-v0", "smoke")}
    assert summary["env"] == "VascularParkour/Escape-v0"
    net = load_policy(tmp_path / "final.npz")
    model = DQN.load(tmp_path / "final_model.zip", device="cpu")
    obs = np.stack([model.observation_space.sample() for _ in range(200)])
    np.testing.assert_array_equal(net.act_batch(obs), model.predict(obs, deterministic=True)[0])
    assert net.meta["preset"] == "smoke" and net.meta["steps"] == 400 and net.derived
    assert model.num_timesteps == 400 and model._n_updates > 0


def test_paper_preset_is_table_s3() -> None:
    p = PRESETS["paper"]
    assert (p.n_envs, p.buffer_size, p.batch_size, p.learning_starts) == (8, 500_000, 256, 5000)
    assert (p.train_freq, p.target_update_interval, p.gamma) == (4, 1000, 0.99)
    assert (p.exploration_initial_eps, p.exploration_final_eps, p.exploration_fraction) == (
        1.0,
        0.01,
        0.4,
    )
    assert (p.learning_rate, p.net_arch, p.eval_every, p.eval_episodes) == (
        1e-4,
        (512, 256),
        5000,
        50,
    )
    assert p.total_steps == 10**6 and not p.double_q


def test_strong_derived_is_strong_plus_derived_features() -> None:
    strong, derived = PRESETS["strong"], PRESETS["strong-derived"]
    assert derived.derived_features and not strong.derived_features
    same = {"name": "x", "notes": "", "derived_features": False}
    assert replace(strong, **same) == replace(derived, **same)  # type: ignore[arg-type]
