"""``parkour bench escape-envs``: what one agent step costs in the paper's escape env
(``VascularParkour/Escape-v0``) and in the navigator-in-the-loop env
(``VascularParkour/NavEscape-v0``), with a uniform random policy, both in one process and
interleaved round by round, so that the ratio holds on a busy machine.

Per env and round it prints agent steps per wall second and per CPU second (process time), the
episodes played, the mean escape length [agent steps] and the success rate; then the ratio of
CPU cost per step, per round and its range.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from typing import Any

HELP = "agent steps per CPU-second in the paper's escape env and in NavEscape-v0"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--paper-steps", type=int, default=3000, help="steps per round (≥ 1)")
    parser.add_argument("--nav-steps", type=int, default=400, help="steps per round (≥ 1)")
    parser.add_argument("--rounds", type=int, default=2, help="interleaved rounds (≥ 1)")
    parser.add_argument("--seed", type=int, default=0)


@dataclass(frozen=True, slots=True)
class Rate:
    steps: int
    wall_s: float
    cpu_s: float
    episodes: int
    successes: int

    @property
    def per_cpu_s(self) -> float:
        return self.steps / self.cpu_s

    def line(self, name: str) -> str:
        length = self.steps / max(self.episodes, 1)
        share = self.successes / max(self.episodes, 1)
        return (f"{name:<14} {self.steps / self.wall_s:8.1f} steps/s wall  "
                f"{self.per_cpu_s:8.1f} per CPU-s  {self.episodes:5d} episodes of "
                f"{length:.1f} steps, {share:.1%} successful")  # fmt: skip


def play(env: Any, steps: int, seed: int) -> Rate:
    """``steps`` random actions from ``reset(seed)``, resetting (unseeded) after each end."""
    import numpy as np

    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    t0, c0 = time.perf_counter(), time.process_time()
    episodes = successes = 0
    for _ in range(steps):
        _, _, term, trunc, info = env.step(int(rng.integers(9)))
        if term or trunc:
            episodes += 1
            successes += bool(info["is_success"])
            env.reset()
    return Rate(steps, time.perf_counter() - t0, time.process_time() - c0, episodes, successes)


def run(args: argparse.Namespace) -> int:
    from backend.cli.errors import UsageError
    from backend.scenarios.nav_escape_env import NavEscapeEnv
    from models.escape_env import EscapeEnv

    if min(args.paper_steps, args.nav_steps, args.rounds) < 1:
        raise UsageError("need --paper-steps, --nav-steps and --rounds ≥ 1")
    ratios = []
    for k in range(args.rounds):
        paper = play(EscapeEnv(), args.paper_steps, args.seed + k)
        nav = play(NavEscapeEnv(), args.nav_steps, args.seed + k)
        ratios.append(paper.per_cpu_s / nav.per_cpu_s)
        print(f"round {k}")
        print("  " + paper.line("Escape-v0"))
        print("  " + nav.line("NavEscape-v0"))
        print(f"  NavEscape-v0 costs {ratios[-1]:.1f}× Escape-v0's CPU per agent step")
    print(f"ratio over {args.rounds} rounds: {min(ratios):.1f}–{max(ratios):.1f}×")
    return 0
