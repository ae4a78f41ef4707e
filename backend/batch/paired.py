"""Controllers compared seed by seed in a sweep (issue #18 item 3): within each scenario and
each setting of the navigator, every two controllers (the rule, the DQN with or without its
one-step filter, with this or that weights file) that played the same seeds, by exact
McNemar on collision-free arrival.

Two arms that differ only in a setting one of them ignores (the rule has no filter and no
weights) are one arm: the rule's rows with ``rl_filter`` on and off are the same games.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from backend.batch.jobs import RL_PARAMS
from backend.batch.spec import PARAM_NAMES


def arm(row: dict[str, Any]) -> str:
    """The controller of a row, with the settings it uses: ``rule``, ``rl``,
    ``rl (no filter)``, ``rl policy=PATH``."""
    name = str(row["controller"])
    if name != "rl":
        return name
    if row.get("rl_filter") is False:
        name += " (no filter)"
    if row.get("policy"):
        name += f" policy={row['policy']}"
    return name


def setting(row: dict[str, Any]) -> tuple[str, tuple[tuple[str, str], ...]]:
    """The scenario and everything else a row ran with but its controller and the
    controller's own settings."""
    skip = {"controller", *RL_PARAMS}
    return str(row["scenario"]), tuple((k, repr(row.get(k))) for k in PARAM_NAMES if k not in skip)


@dataclass(frozen=True, slots=True)
class PairedResult:
    """Arms ``a`` and ``b`` on the ``seeds`` both played in ``scenario``: collision-free
    arrivals of each, the seeds only one of them survived, and the exact McNemar p."""

    scenario: str
    a: str
    b: str
    seeds: int
    cfa_a: int
    cfa_b: int
    only_a: int
    only_b: int
    p_value: float


def paired_controllers(rows: Sequence[dict[str, Any]]) -> list[PairedResult]:
    """Every pair of arms within one scenario and navigator setting, on their common seeds."""
    from scipy.stats import binomtest

    groups: dict[tuple[str, tuple[tuple[str, str], ...]], dict[str, dict[int, bool]]]
    groups = defaultdict(dict)
    for r in rows:
        arms = groups[setting(r)]
        arms.setdefault(arm(r), {})[int(r["seed"])] = bool(r["reached"] and r["collision_free"])
    out: list[PairedResult] = []
    for (scenario, _), arms in groups.items():
        names = sorted(arms)
        for i, a in enumerate(names):
            for b in names[i + 1 :]:
                seeds = sorted(set(arms[a]) & set(arms[b]))
                if not seeds:
                    continue
                only_a = sum(arms[a][s] and not arms[b][s] for s in seeds)
                only_b = sum(arms[b][s] and not arms[a][s] for s in seeds)
                n = only_a + only_b
                p = float(binomtest(only_a, n).pvalue) if n else 1.0
                cfa = (sum(arms[a][s] for s in seeds), sum(arms[b][s] for s in seeds))
                out.append(PairedResult(scenario, a, b, len(seeds), *cfa, only_a, only_b, p))
    return sorted(out, key=lambda r: (r.scenario, r.a, r.b))


def paired_lines(results: Sequence[PairedResult]) -> list[str]:
    """The report's section (nothing when no two controllers played the same seeds)."""
    if not results:
        return []
    lines = [
        "## Controllers, paired",
        "",
        "Within each scenario and navigator setting, two controllers on the seeds both played; "
        "A:B counts the seeds only A (only B) arrived collision-free; exact McNemar p.",
        "",
        "| scenario | A | B | seeds | A | B | A:B | p |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        p = f"{r.p_value:.3g}"
        if r.p_value < 0.05:
            p = f"**{p}**"  # significant at 5 %
        lines.append(
            f"| {r.scenario} | {r.a} | {r.b} | {r.seeds} | {r.cfa_a / r.seeds:.3f} | "
            f"{r.cfa_b / r.seeds:.3f} | {r.only_a}:{r.only_b} | {p} |"
        )
    return [*lines, ""]
