"""Controllers compared seed by seed in a sweep's report: the pairs, their discordant seeds
and the exact McNemar p, known answers on made-up rows."""

from __future__ import annotations

from typing import Any

from backend.batch.paired import paired_controllers, paired_lines
from backend.batch.spec import PARAM_NAMES


def rows(controller: str, wins: list[bool], **params: Any) -> list[dict[str, Any]]:
    base: dict[str, Any] = {k: None for k in PARAM_NAMES}
    base |= {"scenario": "s", "alpha": 6.0, "rl_filter": True, **params}
    return [base | {"controller": controller, "seed": i, "reached": w, "collision_free": True}
            for i, w in enumerate(wins)]  # fmt: skip


def test_two_controllers_on_the_same_seeds_are_compared_pair_by_pair() -> None:
    rule = [True] * 10
    rl = [False] * 7 + [True] * 3  # seeds 0-6 lost: 7 discordant pairs, all the rule's
    found = paired_controllers(rows("rule", rule) + rows("rl", rl))
    assert len(found) == 1
    r = found[0]
    assert (r.a, r.b, r.seeds, r.cfa_a, r.cfa_b, r.only_a, r.only_b) == (
        "rl",
        "rule",
        10,
        3,
        10,
        0,
        7,
    )
    assert abs(r.p_value - 2 * 0.5**7) < 1e-12  # exact two-sided binomial
    text = "\n".join(paired_lines(found))
    assert "| s | rl | rule | 10 | 0.300 | 1.000 | 0:7 | **0.0156** |" in text


def test_the_rule_ignores_the_rl_settings_and_other_settings_are_apart() -> None:
    """The rule with the filter on and off is one arm; the RL without its filter is another;
    a different α is a different comparison; seeds only one arm played are left out."""
    data = rows("rule", [True] * 6) + rows("rule", [True] * 6, rl_filter=False)
    data += rows("rl", [True] * 4 + [False] * 2) + rows("rl", [False] * 6, rl_filter=False)
    data += rows("rule", [True] * 3, alpha=4.0) + rows("rl", [True, False], alpha=4.0)
    found = {(r.a, r.b, r.seeds): r for r in paired_controllers(data)}
    assert set(found) == {("rl", "rl (no filter)", 6), ("rl", "rule", 6),
                          ("rl (no filter)", "rule", 6), ("rl", "rule", 2)}  # fmt: skip
    assert (found["rl", "rule", 6].only_a, found["rl", "rule", 6].only_b) == (0, 2)
    assert found["rl", "rule", 6].p_value == 0.5
    assert (found["rl", "rule", 2].only_b, found["rl", "rule", 2].p_value) == (1, 1.0)
    assert paired_lines(paired_controllers(rows("rule", [True]))) == []


def test_the_report_says_what_an_absent_setting_means() -> None:
    """plan_window None plans around every zone ("all"), policy None is the shipped model, a
    None CPU budget is none."""
    from backend.batch.report import markdown, summarise

    data = rows("rl", [True, True], plan_window=None, frame_budget_ms=None, policy=None)
    data += rows("rl", [True, False], plan_window=300.0, frame_budget_ms=None, policy="b.npz")
    for r in data:
        r |= {"config_id": f"{r['plan_window']}", "frames_to_target": 10, "nav_ms_max": 1.0,
              "nav_ms_hist": [1] * 121}  # fmt: skip
    text = markdown("x", summarise(data))
    assert "`frame_budget_ms=none`" in text
    assert "| all | shipped |" in text and "| 300 | b.npz |" in text
