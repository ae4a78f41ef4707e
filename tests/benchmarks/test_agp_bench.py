"""benchmarks.agp: the arena rows' head-to-head count (Fig. 3's "AGP shorter than WA*")."""

from __future__ import annotations

from benchmarks.agp import shorter_than


def row(arena: int, planner: str, length: float) -> dict[str, object]:
    return {"arena": arena, "planner": planner, "length": length}


def test_shorter_than_counts_strictly_shorter_arenas() -> None:
    rows = [
        row(10, "agp", 100.0), row(10, "wastar", 101.0),
        row(20, "agp", 100.0), row(20, "wastar", 100.0),  # a tie is no win
        row(30, "agp", 102.0), row(30, "wastar", 101.0),
    ]  # fmt: skip
    assert shorter_than(rows, "agp", "wastar") == (1, 3)
    assert shorter_than(rows, "wastar", "agp") == (1, 3)
