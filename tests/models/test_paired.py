"""Paired comparison: McNemar exact test, paired intervals, the --compare CLI, safe rule."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats
from scipy.stats import binomtest

import models.evaluate as evaluate_mod
from backend.cli.main import main
from models.escape_env import DIRECTIONS, EscapeEnv
from models.evaluate import Outcomes, Policy, Reset, filtered_action, play
from models.paired import compare, compare_all, mcnemar_exact, paired_t_p


def outcomes(name: str, success: list[bool], returns: list[float], seed: int = 0) -> Outcomes:
    s = np.array(success, dtype=bool)
    n = len(s)
    return Outcomes(
        name,
        seed,
        s,
        ~s,
        np.zeros(n, dtype=bool),
        np.array(returns, dtype=float),
        np.ones(n, dtype=np.int64),
        0.0,
        0.0,
    )


def test_mcnemar_exact_matches_binomial_test() -> None:
    assert mcnemar_exact(0, 0) == 1.0
    assert mcnemar_exact(0, 5) == pytest.approx(2 * 0.5**5)
    for b, c in [(3, 11), (10, 10), (25, 9), (1, 40)]:
        assert mcnemar_exact(b, c) == pytest.approx(stats.binomtest(b, b + c, 0.5).pvalue)
    assert mcnemar_exact(7, 2) == mcnemar_exact(2, 7)


def test_compare_counts_and_differences() -> None:
    a = outcomes("a", [True, True, False, True, False], [50, 49, -50, 48, -50])
    b = outcomes("b", [True, False, False, False, True], [50, -50, -50, -50, 47])
    p = compare(a, b)
    assert (p.both_success, p.only_a, p.only_b, p.neither) == (1, 2, 1, 1)
    assert p.success_diff == pytest.approx(0.2)
    lo, hi = p.success_diff_ci95
    assert lo < 0.2 < hi
    diff = np.array([0, 99, 0, 98, -97], dtype=float)
    assert p.return_diff == pytest.approx(diff.mean())
    assert p.return_diff_p == pytest.approx(stats.ttest_1samp(diff, 0.0).pvalue)
    assert json.loads(json.dumps(p.as_dict()))["only_a"] == 2


def test_compare_identical_policies_is_null() -> None:
    a = outcomes("a", [True, False, True], [50.0, -50.0, 49.0])
    p = compare(a, outcomes("b", [True, False, True], [50.0, -50.0, 49.0]))
    assert (p.only_a, p.only_b, p.mcnemar_p, p.return_diff_p) == (0, 0, 1.0, 1.0)
    assert paired_t_p(np.full(4, 2.0)) == 0.0


def test_compare_rejects_unpaired_runs() -> None:
    with pytest.raises(ValueError):
        compare(outcomes("a", [True], [1.0]), outcomes("b", [True], [1.0], seed=1))
    runs = [outcomes(n, [True, False], [1.0, 0.0]) for n in "xyz"]
    assert [(p.a, p.b) for p in compare_all(runs)] == [("x", "y"), ("x", "z"), ("y", "z")]


def test_filtered_action_keeps_safe_choice_and_turns_minimally() -> None:
    clear = np.full(9, 5.0)
    assert filtered_action(1, clear) == 1
    clear[[1, 2, 8]] = -1.0  # 0°, 45°, 315° unsafe: nearest safe to 0° are 90° / 270° / stay
    clear[3], clear[7] = 2.0, 4.0
    assert filtered_action(1, clear) == 0  # stay counts as 90° off; its clearance 5 wins
    clear[0] = -1.0
    assert filtered_action(1, clear) == 7  # tie on angle, larger clearance wins
    clear[5] = 9.0
    assert filtered_action(0, clear) == 5  # from an unsafe stay: the largest clearance
    assert filtered_action(4, np.full(9, -1.0)) == 0  # nothing safe: hold
    assert DIRECTIONS.shape == (9, 2)


def test_play_uses_the_same_scenes_for_every_policy(monkeypatch: pytest.MonkeyPatch) -> None:
    starts: dict[str, list[bytes]] = {"rule": [], "random": []}
    real = evaluate_mod.make_policy

    def spy(spec: str, seed: int = 0) -> tuple[Policy, Reset]:
        act, reset = real(spec, seed)

        def first_obs(env: EscapeEnv, obs: np.ndarray) -> int:
            if env.steps == 0:
                starts[spec].append(obs.tobytes())
            return act(env, obs)

        return first_obs, reset

    monkeypatch.setattr(evaluate_mod, "make_policy", spy)
    a, b = play("rule", episodes=6, seed=2), play("random", episodes=6, seed=2)
    assert (a.seed, len(a.success)) == (b.seed, len(b.success)) == (2, 6)
    assert starts["rule"] == starts["random"] and len(set(starts["rule"])) == 6


def test_compare_cli_json(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["eval-escape", "--compare", "rule,random", "--episodes", "5", "--json"]
    assert main(args) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["episodes"] == 5 and [r["policy"] for r in doc["results"]] == ["rule", "random"]
    (pair,) = doc["pairs"]
    assert pair["a"] == "rule" and pair["b"] == "random"
    assert pair["both_success"] + pair["only_a"] + pair["only_b"] + pair["neither"] == 5
    discordant = pair["only_a"] + pair["only_b"]
    expected = binomtest(pair["only_a"], discordant).pvalue if discordant else 1.0  # exact test
    assert pair["mcnemar_p"] == pytest.approx(expected, abs=1e-3)


def test_compare_cli_rejects_bad_lists() -> None:
    assert main(["eval-escape", "--compare", "rule", "--episodes", "2"]) == 2
    assert main(["eval-escape", "--compare", "rule,rule", "--episodes", "2"]) == 2
    assert main(["eval-escape", "--compare", "rule,safe:random", "--episodes", "2"]) == 2
