"""Retention's choice of runs to delete: age, then size, oldest first, pinned runs kept."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from backend.recording.retention import GB, RetentionPolicy, RunUsage, runs_to_prune

DAY = 86_400.0
NOW = 100 * DAY


def run(run_id: int, age_days: float, gb: float, pinned: bool = False) -> RunUsage:
    return RunUsage(run_id, NOW - age_days * DAY, pinned, int(gb * GB))


def test_no_bound_keeps_everything() -> None:
    runs = [run(1, 50, 10), run(2, 1, 10)]
    assert runs_to_prune(runs, RetentionPolicy(), NOW) == []


def test_age_bound_deletes_old_unpinned_runs() -> None:
    runs = [run(1, 40, 1), run(2, 31, 1, pinned=True), run(3, 10, 1)]
    assert runs_to_prune(runs, RetentionPolicy(max_age_days=30), NOW) == [1]
    unpinned = RetentionPolicy(max_age_days=30, keep_pinned=False)
    assert runs_to_prune(runs, unpinned, NOW) == [1, 2]


def test_size_bound_deletes_the_oldest_first_until_it_fits() -> None:
    runs = [run(3, 1, 4), run(1, 3, 4, pinned=True), run(2, 2, 4), run(4, 0, 4)]
    # 16 GB against a 9 GB cap: the oldest unpinned (2, then 3) go; pinned run 1 stays
    assert runs_to_prune(runs, RetentionPolicy(max_gb=9), NOW) == [2, 3]


@given(
    sizes=st.lists(st.floats(0.0, 5.0), min_size=1, max_size=12),
    cap=st.floats(0.5, 20.0),
    pins=st.lists(st.booleans(), min_size=12, max_size=12),
)
def test_after_pruning_the_unpinned_fit_and_no_pinned_run_goes(
    sizes: list[float], cap: float, pins: list[bool]
) -> None:
    runs = [run(i, len(sizes) - i, s, pins[i]) for i, s in enumerate(sizes)]
    doomed = set(runs_to_prune(runs, RetentionPolicy(max_gb=cap), NOW))
    kept = [r for r in runs if r.run_id not in doomed]
    assert not any(r.pinned for r in runs if r.run_id in doomed)
    pinned_bytes = sum(r.size_bytes for r in kept if r.pinned)
    assert sum(r.size_bytes for r in kept) <= max(cap * GB, pinned_bytes)
    # minimal: undeleting the newest deleted run would break the cap
    if doomed:
        newest = max((r for r in runs if r.run_id in doomed), key=lambda r: r.started_at)
        assert sum(r.size_bytes for r in kept) + newest.size_bytes > cap * GB


@pytest.mark.parametrize(
    ("text", "reason"),
    [("max_gb=-1", "finite number"), ("bogus=1", "takes max_gb"), ("max_gb=inf", "finite")],
)
def test_bad_policies_are_refused(text: str, reason: str) -> None:
    with pytest.raises(ValueError, match=reason):
        RetentionPolicy.parse(text)
