"""Paired comparison of two escape policies on the same seeded episodes.

Episode i is the same scene for every policy (:func:`models.evaluate.play`), so success is
compared with McNemar's exact test on the discordant pairs (b = only A succeeds, c = only B
succeeds; two-sided p = min(1, 2·P[Bin(b + c, ½) ≤ min(b, c)])), and success and return by the
per-episode differences A − B with a Student-t 95 % interval (for success this is the paired
Wald interval (b − c)/n ± t·s/√n) and a paired t-test p-value for the return.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy import stats

from models.evaluate import Outcomes, t_ci


@dataclass(frozen=True, slots=True)
class PairedResult:
    """A vs B on ``episodes`` shared episodes; differences are A − B."""

    a: str
    b: str
    episodes: int
    both_success: int
    only_a: int  # b in McNemar's notation
    only_b: int  # c
    neither: int
    mcnemar_p: float
    success_diff: float
    success_diff_ci95: tuple[float, float]
    return_diff: float
    return_diff_ci95: tuple[float, float]
    return_diff_p: float

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["success_diff_ci95"] = list(self.success_diff_ci95)
        out["return_diff_ci95"] = list(self.return_diff_ci95)
        return out


def mcnemar_exact(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value from the discordant counts."""
    n = only_a + only_b
    if n == 0:
        return 1.0
    return float(min(1.0, 2.0 * stats.binom.cdf(min(only_a, only_b), n, 0.5)))


def paired_t_p(diff: np.ndarray) -> float:
    """Two-sided paired t-test p-value of mean(diff) = 0 (1.0 when every diff is equal)."""
    if len(diff) < 2:
        return 1.0
    if float(np.std(diff)) == 0.0:
        return 1.0 if float(np.mean(diff)) == 0.0 else 0.0
    return float(stats.ttest_1samp(diff, 0.0).pvalue)


def compare(a: Outcomes, b: Outcomes) -> PairedResult:
    """Paired statistics of ``a`` against ``b`` (same seed, same episode count)."""
    if a.seed != b.seed or len(a.success) != len(b.success):
        raise ValueError("paired comparison needs the same seed and episode count")
    sa, sb = a.success, b.success
    only_a, only_b = int(np.sum(sa & ~sb)), int(np.sum(~sa & sb))
    ds = sa.astype(np.float64) - sb.astype(np.float64)
    dr = a.returns - b.returns
    return PairedResult(
        a=a.policy,
        b=b.policy,
        episodes=len(sa),
        both_success=int(np.sum(sa & sb)),
        only_a=only_a,
        only_b=only_b,
        neither=int(np.sum(~sa & ~sb)),
        mcnemar_p=mcnemar_exact(only_a, only_b),
        success_diff=float(ds.mean()),
        success_diff_ci95=t_ci(ds),
        return_diff=float(dr.mean()),
        return_diff_ci95=t_ci(dr),
        return_diff_p=paired_t_p(dr),
    )


def compare_all(outcomes: list[Outcomes]) -> list[PairedResult]:
    """Every pair (i < j) of ``outcomes``, in input order."""
    return [
        compare(outcomes[i], outcomes[j])
        for i in range(len(outcomes))
        for j in range(i + 1, len(outcomes))
    ]
