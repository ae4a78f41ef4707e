"""Evaluation: confidence intervals, action quantisation, the --json contract, shipped model."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from backend.cli.main import main
from models.evaluate import concat, direction_to_action, evaluate, play, t_ci, wilson_ci

# The shipped model (strong-derived, seed 0) on 1000 seeded episodes, seed 0: 98.5 % (CI
# 97.5–99.1 %; 98.34 % on 5000, models/MODEL_CARD.md). 200 episodes have a standard error
# of ~0.9 %, so 0.96 sits ~2.9 SE below the measured rate.
SHIPPED_SUCCESS_THRESHOLD = 0.96
# The paper's recipe (models/escape_dqn_paper.npz, Table S2, 10⁶ steps) on the same 1000
# episodes: 97.8 % (96.7–98.5 %, models/MODEL_CARD.md); 200 episodes have a standard error of
# ~1 %, so 0.94 sits ~3.7 SE below it.
PAPER_SUCCESS_THRESHOLD = 0.94


def test_wilson_interval_known_values() -> None:
    lo, hi = wilson_ci(50, 100)
    assert (lo, hi) == pytest.approx((0.4038, 0.5962), abs=1e-4)
    assert wilson_ci(0, 10)[0] == 0.0 and wilson_ci(10, 10)[1] == 1.0
    lo, hi = wilson_ci(97, 100)
    assert lo < 0.97 < hi <= 1.0


def test_t_interval_brackets_the_mean() -> None:
    x = np.random.default_rng(0).normal(3.0, 2.0, size=400)
    lo, hi = t_ci(x)
    assert lo < x.mean() < hi and hi - lo == pytest.approx(2 * 1.966 * 2.0 / 20, rel=0.1)


def test_direction_to_action() -> None:
    assert direction_to_action(None) == 0
    assert direction_to_action(np.array([1.0, 0.0])) == 1
    assert direction_to_action(np.array([0.0, 1.0])) == 3
    assert direction_to_action(np.array([-0.6, -0.8])) == 6  # nearest to 225°


#: Wilson 95 % intervals of k successes in 4 trials (z = 1.96; k = 2 gives 0.5 ± 0.35).
WILSON_OF_4 = {
    0: (0.0, 0.4899), 1: (0.0456, 0.6994), 2: (0.1500, 0.8500),
    3: (0.3006, 0.9544), 4: (0.5101, 1.0),
}  # fmt: skip


def test_eval_json_contract(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval-escape", "--policy", "rule", "--episodes", "4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"policy", "episodes", "success_rate", "success_ci95", "mean_return"} <= set(out)
    assert out["policy"] == "rule" and out["episodes"] == 4
    lo, hi = out["success_ci95"]
    k = round(out["success_rate"] * 4)
    assert out["success_rate"] == k / 4  # a count of the four episodes
    assert (lo, hi) == pytest.approx(WILSON_OF_4[k], abs=1e-4)


def test_eval_is_seeded() -> None:
    a = evaluate("random", episodes=5, seed=3)
    b = evaluate("random", episodes=5, seed=3)
    assert (a.success_rate, a.mean_return) == (b.success_rate, b.mean_return)


@pytest.mark.parametrize("policy", ["random", "rule"])
def test_any_split_of_the_episodes_plays_the_same_games(policy: str) -> None:
    whole = play(policy, episodes=7, seed=4)
    parts = concat([play(policy, episodes=3, seed=4), play(policy, episodes=4, seed=4, first=3)])
    for name in ("success", "collided", "truncated", "returns", "lengths"):
        assert getattr(parts, name).tolist() == getattr(whole, name).tolist(), name
    assert play(policy, episodes=4, seed=4, first=3).returns.tolist() != whole.returns[:4].tolist()
    with pytest.raises(ValueError, match="different evaluations"):
        concat([whole, play(policy, episodes=1, seed=5)])


def test_bad_policy_is_a_usage_error() -> None:
    assert main(["eval-escape", "--policy", "/nonexistent.npz", "--episodes", "1"]) == 2


def test_shipped_model_clears_threshold() -> None:
    res = evaluate("shipped", episodes=200, seed=0)
    assert res.success_rate >= SHIPPED_SUCCESS_THRESHOLD


def test_the_paper_recipe_model_clears_its_threshold_by_name(
    capsys: pytest.CaptureFixture[str],
) -> None:
    res = evaluate("paper", episodes=200, seed=0)
    assert res.success_rate >= PAPER_SUCCESS_THRESHOLD
    assert main(["eval-escape", "--policy", "safe:paper", "--episodes", "2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["policy"] == "safe:paper"


def test_eval_video_renders_the_training_env_without_changing_outcomes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plain = ["eval-escape", "--policy", "rule", "--episodes", "3", "--json"]
    assert main(plain) == 0
    without = json.loads(capsys.readouterr().out)
    out = tmp_path / "s4.mp4"
    assert main([*plain, "--video", str(out), "--video-episodes", "2"]) == 0
    captured = capsys.readouterr()
    timing = {"elapsed_s", "us_per_decision"}
    with_video = json.loads(captured.out)
    assert {k: v for k, v in with_video.items() if k not in timing} == {
        k: v for k, v in without.items() if k not in timing
    }
    video = cv2.VideoCapture(str(out))
    n = int(video.get(cv2.CAP_PROP_FRAME_COUNT))
    ok, frame = video.read()
    video.release()
    assert ok and frame.shape[2] == 3 and f"({n} frames)" in captured.err
    assert n >= 4  # the first and the last state of each of the 2 episodes, at least


def test_eval_video_needs_positive_episodes() -> None:
    assert (
        main(["eval-escape", "--episodes", "1", "--video", "x.mp4", "--video-episodes", "0"]) == 2
    )
