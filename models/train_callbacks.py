"""Training callbacks: periodic evaluation with best-snapshot (Algorithm 5) and a tqdm bar."""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from models.escape_env import ENV_ID, EscapeEnv

EVAL_SEED0 = 10_000_000  # evaluation episodes use seeds EVAL_SEED0 + i, disjoint from training
#: The columns of ``eval.csv``: one row per in-training evaluation.
EVAL_COLUMNS = ("steps", "success_rate", "mean_return", "mean_length", "env", "recipe")


def run_episodes(
    env: gym.Env[Any, Any], act: Callable[[np.ndarray], int], episodes: int, seed0: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Play seeded episodes; return (success flags, returns, agent-step lengths)."""
    success = np.zeros(episodes, dtype=bool)
    returns = np.zeros(episodes)
    lengths = np.zeros(episodes, dtype=np.int64)
    for i in range(episodes):
        obs, _ = env.reset(seed=seed0 + i)
        done = False
        while not done:
            obs, r, term, trunc, info = env.step(act(obs))
            returns[i] += r
            lengths[i] += 1
            done = term or trunc
        success[i] = bool(info["is_success"])
    return success, returns, lengths


class EvalSnapshot(BaseCallback):
    """Every ``every`` transitions, play ``episodes`` greedy episodes in a separate env.

    Logs mean return, length and success rate (CSV + SB3 logger) and calls ``snapshot``
    when success beats the best so far, ties broken by higher return (paper, Evaluation).
    Every CSV row names the env version and the recipe it comes from.
    """

    def __init__(
        self,
        every: int,
        episodes: int,
        csv_path: Path,
        snapshot: Callable[[Any], None],
        recipe: str = "",
        env: gym.Env[Any, Any] | None = None,
        env_id: str = ENV_ID,
    ) -> None:
        super().__init__()
        self.every, self.episodes = every, episodes
        self.csv_path, self.snapshot = csv_path, snapshot
        self.recipe = recipe
        self.env = env if env is not None else EscapeEnv()
        self.env_id = env_id
        self.best: tuple[float, float] = (-1.0, -np.inf)
        self.last: tuple[float, float] | None = None
        self._next = every

    def _on_training_start(self) -> None:
        with self.csv_path.open("w", newline="") as fh:
            csv.writer(fh).writerow(EVAL_COLUMNS)

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._next += self.every
            self.evaluate()
        return True

    def evaluate(self) -> tuple[float, float]:
        def act(obs: np.ndarray) -> int:
            action, _ = self.model.predict(obs, deterministic=True)
            return int(action)

        success, returns, lengths = run_episodes(self.env, act, self.episodes, EVAL_SEED0)
        rate, ret = float(success.mean()), float(returns.mean())
        self.logger.record("eval/success_rate", rate)
        self.logger.record("eval/mean_return", ret)
        self.logger.record("eval/mean_length", float(lengths.mean()))
        with self.csv_path.open("a", newline="") as fh:
            row = [self.num_timesteps, rate, ret, float(lengths.mean()), self.env_id, self.recipe]
            csv.writer(fh).writerow(row)
        self.last = (rate, ret)
        if (rate, ret) > self.best:
            self.best = (rate, ret)
            self.snapshot(self.model)
        return rate, ret


class TqdmBar(BaseCallback):
    """A tqdm progress bar over environment transitions, with the last evaluation's success
    rate and the best so far."""

    def __init__(self, total: int, evaluator: EvalSnapshot | None = None) -> None:
        super().__init__()
        self.total = total
        self.evaluator = evaluator
        self.bar: tqdm[Any] | None = None
        self._shown: tuple[float, float] | None = None

    def _on_training_start(self) -> None:
        self.bar = tqdm(total=self.total, unit="step", mininterval=5.0, dynamic_ncols=True)

    def _on_step(self) -> bool:
        assert self.bar is not None
        self.bar.update(self.num_timesteps - self.bar.n)
        last = self.evaluator.last if self.evaluator is not None else None
        if last is not None and last != self._shown:
            assert self.evaluator is not None
            self._shown = last
            best = self.evaluator.best[0]
            self.bar.set_postfix_str(f"success {last[0]:.0%} (best {best:.0%})", refresh=False)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()
