"""Evaluate escape policies on seeded episodes of :class:`models.escape_env.EscapeEnv`.

Success rate gets a Wilson score 95 % interval, mean return a Student-t 95 % interval.
Episode ``i`` of an evaluation with seed ``S`` uses ``reset(seed=EVAL_BASE + S·10⁶ + i)``,
disjoint from training seeds and from the in-training evaluation seeds.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from models.escape_env import DIRECTIONS, EscapeEnv
from models.policy import NAMED, load_policy
from models.rl_controller import RLEscapeController, one_step_clearance
from planners.escape.rule import RuleEscapeController

EVAL_BASE = 20_000_000
Policy = Callable[[EscapeEnv, np.ndarray], int]
#: Called before each episode with that episode's reset seed: a policy's state (a held
#: decision, a random stream) depends on the episode alone, so any split of the episodes
#: over workers plays the same games.
Reset = Callable[[int], None]


@dataclass(frozen=True, slots=True)
class EvalResult:
    """Figures of one evaluation (the ``--json`` contract plus extras)."""

    policy: str
    episodes: int
    success_rate: float
    success_ci95: tuple[float, float]
    mean_return: float
    return_ci95: tuple[float, float]
    collision_rate: float
    truncation_rate: float
    mean_length: float
    seed: int
    elapsed_s: float
    us_per_decision: float  # mean wall time of one policy call [µs]

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["success_ci95"] = list(self.success_ci95)
        out["return_ci95"] = list(self.return_ci95)
        return out


def wilson_ci(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return (lo, hi)


def t_ci(values: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """Student-t interval for the mean of ``values``."""
    n = len(values)
    mean = float(np.mean(values)) if n else 0.0
    if n < 2:
        return (mean, mean)
    half = float(stats.t.ppf(0.5 + level / 2, n - 1)) * float(np.std(values, ddof=1)) / math.sqrt(n)
    return (mean - half, mean + half)


def direction_to_action(direction: np.ndarray | None) -> int:
    """Nearest of the 8 compass actions to a unit ``direction``; 0 (stay) for None."""
    if direction is None:
        return 0
    return 1 + int(np.argmax(DIRECTIONS[1:] @ direction))


def rule_policy(hold_frames: int = 3) -> tuple[Policy, Reset]:
    """The rule-based controller, quantised to the env's 9 actions; returns (act, reset)."""
    ctrl = RuleEscapeController(hold_frames)

    def act(env: EscapeEnv, _obs: np.ndarray) -> int:
        heading = math.atan2(env.heading[1], env.heading[0])
        d = env.disks
        dec = ctrl.step(
            env.robot, heading, env.config.robot_speed, d.pos, env.safety_radii(), d.vel
        )
        return 0 if dec.hold else direction_to_action(dec.direction)

    return act, lambda _seed: ctrl.reset()


def filtered_action(preferred: int, clearance: np.ndarray) -> int:
    """``preferred`` if its one-frame clearance is ≥ 0, else the nearest safe action; 0 if none.

    "Nearest" is the smallest angle to ``preferred``'s direction (for ``preferred`` = 0, any
    direction), ties broken by the larger clearance [px].  The same one-step filter as the
    navigator's RL controller (:func:`models.rl_controller.one_step_clearance`), so the rule and
    the DQN can be compared with identical safety logic.
    """
    safe = clearance >= 0.0
    if safe[preferred]:
        return preferred
    if not safe.any():
        return 0
    align = DIRECTIONS @ DIRECTIONS[preferred] if preferred else np.zeros(len(DIRECTIONS))
    cand = np.flatnonzero(safe)
    best = max(cand, key=lambda a: (round(float(align[a]), 9), float(clearance[a])))
    return int(best)


def safe_rule_policy(hold_frames: int = 3) -> tuple[Policy, Reset]:
    """The rule-based controller behind the RL controller's one-step collision filter."""
    act_rule, reset = rule_policy(hold_frames)

    def act(env: EscapeEnv, obs: np.ndarray) -> int:
        d = env.disks
        clear = one_step_clearance(
            env.robot, env.config.robot_speed, d.pos, env.safety_radii(), d.vel, env.config.delta
        )
        return filtered_action(act_rule(env, obs), clear)

    return act, reset


def make_policy(spec: str, seed: int = 0) -> tuple[Policy, Reset]:
    """``shipped`` | ``paper`` | ``random`` | ``rule`` | ``safe:rule`` | ``safe:PATH|NAME`` |
    ``PATH`` (NAME: a shipped weights file, :data:`models.policy.NAMED`);
    ``random`` draws from a stream seeded by ``seed`` and each episode's reset seed."""
    if spec == "random":
        rng = [np.random.default_rng(seed)]

        def reseed(episode_seed: int) -> None:
            rng[0] = np.random.default_rng([seed, episode_seed])

        return (lambda _e, _o: int(rng[0].integers(9))), reseed
    if spec == "rule":
        return rule_policy()
    if spec == "safe:rule":
        return safe_rule_policy()
    if spec.startswith("safe:"):
        ctrl = RLEscapeController(_path(spec[5:]))

        def safe(env: EscapeEnv, _obs: np.ndarray) -> int:
            d = env.disks
            return ctrl.choose(env.robot, env.config.robot_speed, d.pos, env.safety_radii(), d.vel)

        return safe, lambda _seed: ctrl.reset()
    net = load_policy(_path(spec))
    return (lambda _e, obs: net.act(obs)), lambda _seed: None


def _path(spec: str) -> Path:
    return NAMED.get(spec, Path(spec))


@dataclass(frozen=True, slots=True)
class Outcomes:
    """Per-episode results of one policy on seeded episodes (index i = episode seed offset)."""

    policy: str
    seed: int
    success: NDArray[np.bool_]
    collided: NDArray[np.bool_]
    truncated: NDArray[np.bool_]
    returns: NDArray[np.float64]
    lengths: NDArray[np.int64]
    elapsed_s: float
    act_time_s: float


def episode_seed(seed: int, i: int) -> int:
    """``reset`` seed of episode ``i`` of an evaluation with seed ``seed``."""
    return EVAL_BASE + seed * 1_000_000 + i


FrameSink = Callable[[NDArray[np.uint8]], None]


def play(
    spec: str,
    episodes: int = 1000,
    seed: int = 0,
    frames: FrameSink | None = None,
    video_episodes: int = 0,
    first: int = 0,
) -> Outcomes:
    """Play episodes ``first`` … ``first + episodes − 1`` of policy ``spec``; episode i is the
    same scene for every policy (the paired design of :mod:`models.paired`), and the same
    game however the episodes are split (:func:`concat` joins the parts).  With ``frames``,
    the first ``video_episodes`` episodes played are rendered (RGB, every agent step; Movie
    S4(ii)) into it; rendering never changes an outcome."""
    act, reset = make_policy(spec, seed)
    env = EscapeEnv(render_mode="rgb_array" if frames is not None else None)
    success = np.zeros(episodes, dtype=bool)
    collided = np.zeros(episodes, dtype=bool)
    truncated = np.zeros(episodes, dtype=bool)
    returns, lengths = np.zeros(episodes), np.zeros(episodes, dtype=np.int64)
    t0 = time.perf_counter()
    act_time = 0.0
    for i in range(episodes):
        obs, _ = env.reset(seed=episode_seed(seed, first + i))
        reset(episode_seed(seed, first + i))
        sink = frames if frames is not None and i < video_episodes else None
        term = trunc = False
        while not (term or trunc):
            if sink is not None:
                sink(_rendered(env))
            t = time.perf_counter()
            action = act(env, obs)
            act_time += time.perf_counter() - t
            obs, r, term, trunc, info = env.step(action)
            returns[i] += r
            lengths[i] += 1
        if sink is not None:
            sink(_rendered(env))  # the episode's last state: the exit or the collision
        success[i], truncated[i] = bool(info["is_success"]), trunc
        collided[i] = term and not success[i]
    elapsed = time.perf_counter() - t0
    return Outcomes(spec, seed, success, collided, truncated, returns, lengths, elapsed, act_time)


def concat(parts: Sequence[Outcomes]) -> Outcomes:
    """One policy's consecutive parts as one evaluation; the times are summed (CPU-seconds
    over every worker, not the wall time)."""
    if not parts:
        raise ValueError("no outcomes to join")
    a = parts[0]
    if any((p.policy, p.seed) != (a.policy, a.seed) for p in parts):
        raise ValueError("parts of different evaluations cannot be joined")

    def joined(name: str) -> Any:
        return np.concatenate([getattr(p, name) for p in parts])

    return Outcomes(
        a.policy, a.seed, joined("success"), joined("collided"), joined("truncated"),
        joined("returns"), joined("lengths"), sum(p.elapsed_s for p in parts),
        sum(p.act_time_s for p in parts),
    )  # fmt: skip


def summarise(out: Outcomes) -> EvalResult:
    """Success rate (Wilson CI), mean return (t CI) and failure split of ``out``."""
    n = len(out.success)
    return EvalResult(
        policy=out.policy,
        episodes=n,
        success_rate=float(out.success.mean()),
        success_ci95=wilson_ci(int(out.success.sum()), n),
        mean_return=float(out.returns.mean()),
        return_ci95=t_ci(out.returns),
        collision_rate=float(out.collided.mean()),
        truncation_rate=float(out.truncated.mean()),
        mean_length=float(out.lengths.mean()),
        seed=out.seed,
        elapsed_s=out.elapsed_s,
        us_per_decision=1e6 * out.act_time_s / max(1.0, float(out.lengths.sum())),
    )


def evaluate(
    spec: str,
    episodes: int = 1000,
    seed: int = 0,
    frames: FrameSink | None = None,
    video_episodes: int = 0,
) -> EvalResult:
    """Play ``episodes`` seeded episodes with policy ``spec`` and summarise them."""
    return summarise(play(spec, episodes, seed, frames, video_episodes))


def _rendered(env: EscapeEnv) -> NDArray[np.uint8]:
    image = env.render()
    assert image is not None  # the env was made with render_mode="rgb_array"
    return image
