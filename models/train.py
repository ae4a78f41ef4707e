"""Train the DQN escape controller (paper Algorithm 5, Table S2) with Stable-Baselines3.

Outputs in ``out``: ``best.npz`` (best evaluation snapshot) and ``final.npz`` (numpy weights,
see :mod:`models.policy`), ``final_model.zip`` (SB3), ``eval.csv``, ``progress.csv`` and
``tb/`` (TensorBoard), ``learning_curve.png`` and ``summary.json`` (wall time, figures).
"""

from __future__ import annotations

import importlib
import json
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium.envs.registration import load_env_creator
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from models.double_dqn import DoubleDQN
from models.escape_env import ENV_ID, EscapeEnvConfig
from models.features import DerivedFlatten, ScaledFlatten, position_scale
from models.policy import save_weights
from models.presets import TrainPreset
from models.train_callbacks import EVAL_SEED0, EvalSnapshot, TqdmBar, run_episodes


class LinearDecay:
    """λ(p) = λ_0 · p with p = SB3's progress_remaining (1 → 0): the paper's 1e-4 → 0."""

    def __init__(self, start: float) -> None:
        self.start = start

    def __call__(self, progress_remaining: float) -> float:
        return self.start * progress_remaining


@dataclass(frozen=True, slots=True)
class TrainResult:
    out: Path
    wall_time_s: float
    best: tuple[float, float]
    random_baseline: tuple[float, float]


def layers_of(model: DQN) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """(weights, biases) of the online Q-network's Linear layers, in order."""
    linears = [m for m in model.q_net.q_net if isinstance(m, th.nn.Linear)]
    weights = [m.weight.detach().cpu().numpy().astype(np.float32) for m in linears]
    biases = [m.bias.detach().cpu().numpy().astype(np.float32) for m in linears]
    return weights, biases


def input_scale_of(model: DQN) -> np.ndarray | None:
    """The fixed input scale of a :class:`ScaledFlatten` extractor, or None."""
    extractor = model.q_net.features_extractor
    if isinstance(extractor, ScaledFlatten):
        return extractor.scale.detach().cpu().numpy().astype(np.float32)
    return None


def export_npz(model: DQN, path: Path, meta: dict[str, Any]) -> None:
    weights, biases = layers_of(model)
    meta = meta | {"steps": int(model.num_timesteps)}
    save_weights(path, weights, biases, meta, input_scale=input_scale_of(model))


def policy_kwargs_for(preset: TrainPreset) -> dict[str, Any]:
    kwargs: dict[str, Any] = {"net_arch": list(preset.net_arch)}
    if preset.position_scale_px is not None:
        scale = position_scale(EscapeEnvConfig().d_max, preset.position_scale_px)
        cls = DerivedFlatten if preset.derived_features else ScaledFlatten
        kwargs |= {"features_extractor_class": cls}
        kwargs |= {"features_extractor_kwargs": {"scale": scale}}
    return kwargs


def env_class(env_id: str) -> type[gym.Env[Any, Any]]:
    """The env class registered as ``env_id``; ``module:id`` imports ``module`` first (as
    ``gymnasium.make`` does), which registers an env defined above this package
    (``backend.scenarios.nav_escape_env:VascularParkour/NavEscape-v0``)."""
    module, _, name = env_id.rpartition(":")
    if module:
        importlib.import_module(module)
    creator: object = load_env_creator(str(gym.spec(name).entry_point))
    if not (isinstance(creator, type) and issubclass(creator, gym.Env)):
        raise TypeError(f"{env_id} is not registered as a gymnasium.Env class")
    return creator


def env_name(env_id: str) -> str:
    """``env_id`` without its module: the registered id."""
    return env_id.rpartition(":")[2]


def build_model(
    preset: TrainPreset,
    seed: int,
    vec: str = "subproc",
    env_id: str = ENV_ID,
    env_kwargs: dict[str, Any] | None = None,
) -> DQN:
    """SB3 (Double) DQN for ``preset`` over ``n_envs`` seeded workers of ``env_id``."""
    cls = SubprocVecEnv if vec == "subproc" else DummyVecEnv
    env = make_vec_env(env_class(env_id), n_envs=preset.n_envs, seed=seed, vec_env_cls=cls,
                       env_kwargs=env_kwargs)  # fmt: skip
    algo = DoubleDQN if preset.double_q else DQN
    return algo(
        "MlpPolicy",
        env,
        learning_rate=LinearDecay(preset.learning_rate),
        buffer_size=preset.buffer_size,
        learning_starts=preset.learning_starts,
        batch_size=preset.batch_size,
        gamma=preset.gamma,
        train_freq=preset.train_freq,
        gradient_steps=preset.gradient_steps,
        target_update_interval=preset.target_update_interval,
        exploration_fraction=preset.exploration_fraction,
        exploration_initial_eps=preset.exploration_initial_eps,
        exploration_final_eps=preset.exploration_final_eps,
        policy_kwargs=policy_kwargs_for(preset),
        tensorboard_log=None,
        seed=seed,
        verbose=0,
        device="cpu",
    )


def random_baseline(
    episodes: int = 200,
    seed: int = 0,
    env_id: str = ENV_ID,
    env_kwargs: dict[str, Any] | None = None,
) -> tuple[float, float]:
    """(success rate, mean return) of the uniform random policy on the evaluation seeds."""
    env = env_class(env_id)(**(env_kwargs or {}))
    rng = np.random.default_rng(seed)
    success, returns, _ = run_episodes(env, lambda _o: int(rng.integers(9)), episodes, EVAL_SEED0)
    return float(success.mean()), float(returns.mean())


def train(
    preset: TrainPreset,
    out: Path,
    seed: int = 0,
    steps: int | None = None,
    vec: str = "subproc",
    progress: bool = True,
    env_id: str = ENV_ID,
    env_kwargs: dict[str, Any] | None = None,
    eval_kwargs: dict[str, Any] | None = None,
) -> TrainResult:
    """Run one training in ``env_id`` (``[module:]id``, :func:`env_class`) made with
    ``env_kwargs``, evaluated (and its best snapshot chosen, with the random baseline) in one
    made with ``eval_kwargs`` (None: ``env_kwargs``); see the module docstring for what lands
    in ``out``."""
    th.set_num_threads(1)
    out.mkdir(parents=True, exist_ok=True)
    total = steps if steps is not None else preset.total_steps
    name = env_name(env_id)
    meta: dict[str, Any] = {"preset": preset.name, "seed": seed, "total_steps": total}
    meta |= {"obs_dim": 16, "features": "derived" if preset.derived_features else "plain"}
    meta |= {"env": name}
    paper = name == ENV_ID  # 200 baseline episodes there (the paper's figure); else an eval's
    judged = env_kwargs if eval_kwargs is None else eval_kwargs
    baseline = random_baseline(200 if paper else preset.eval_episodes, 0, env_id, judged)
    t0 = time.perf_counter()
    model = build_model(preset, seed, vec, env_id, env_kwargs)
    model.set_logger(configure(str(out / "log"), ["csv", "tensorboard"]))
    evaluator = EvalSnapshot(
        every=preset.eval_every,
        episodes=preset.eval_episodes,
        csv_path=out / "eval.csv",
        snapshot=lambda m: export_npz(m, out / "best.npz", meta),
        recipe=preset.name,
        env=env_class(env_id)(**(judged or {})),
        env_id=name,
    )
    bar = TqdmBar(total, evaluator)
    callbacks: list[BaseCallback] = [evaluator, bar] if progress else [evaluator]
    model.learn(total_timesteps=total, callback=callbacks, log_interval=50)
    wall = time.perf_counter() - t0
    export_npz(model, out / "final.npz", meta)
    model.save(out / "final_model.zip", exclude=["replay_buffer"])
    model.get_env().close()  # type: ignore[union-attr]
    model.logger.close()
    if not (out / "best.npz").exists():
        export_npz(model, out / "best.npz", meta)
    summary = {
        "preset": preset.as_dict(),
        "env": name,
        "env_config": {k: repr(v) for k, v in (env_kwargs or {}).items()},
        "eval_env_config": {k: repr(v) for k, v in (judged or {}).items()},
        "seed": seed,
        "steps": total,
        "wall_time_s": wall,
        "best_eval": {"success_rate": evaluator.best[0], "mean_return": evaluator.best[1]},
        "random_baseline": {"success_rate": baseline[0], "mean_return": baseline[1]},
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    _plot(out, baseline, f"{preset.name} on {name}, seed {seed}")
    return TrainResult(out, wall, evaluator.best, baseline)


def _plot(out: Path, baseline: tuple[float, float], title: str) -> None:
    from models.curves import plot_learning_curve

    plot_learning_curve(out / "eval.csv", out / "learning_curve.png", baseline, title)
