"""``parkour bench safety`` with tiny settings: the report's shape and that ``--check`` fails on
a missed target.  Never whether this machine meets a target (the bench's figures say that)."""

import json
import math
from typing import Any

import pytest

from backend.cli.main import main
from backend.loop.safety import MANUAL_TTL_S
from benchmarks import safety

FIGURES = ("estop_latch_ms", "estop_answer_ms", "loop_quiet_ms", "loop_busy_ms", "deadman_ms")
TARGETS = {"estop_ms": 100.0, "loop_p99_ratio": 2.0, "deadman_ms": 150.0}


@pytest.mark.slow
@pytest.mark.timeout(240)  # ≈ 20 s on a quiet machine; the blockers make it slow under load
def test_the_bench_reports_every_figure_and_check_fails_on_an_impossible_target(
    capsys: pytest.CaptureFixture[str],
) -> None:
    argv = ["bench", "safety", "--quick", "--json", "--check", "--estop-target-ms", "0"]
    assert main(argv) == 1  # no E-stop latches in 0 ms
    r = json.loads(capsys.readouterr().out)
    sizes = r["sizes"]
    assert sizes == safety.QUICK
    counts = {"estop_latch_ms": sizes["presses"], "estop_answer_ms": sizes["presses"]}
    counts |= {"loop_quiet_ms": sizes["frames"], "loop_busy_ms": sizes["frames"]}
    counts |= {"deadman_ms": sizes["refreshes"]}
    for name in FIGURES:
        figure = r[name]
        assert figure["n"] == counts[name], name
        assert all(math.isfinite(figure[k]) and figure[k] > 0 for k in ("p50", "p99", "max"))
        assert figure["p50"] <= figure["p99"] <= figure["max"], name
    assert r["loop_quiet_ms"]["fps"] > 0 and r["loop_busy_ms"]["fps"] > 0
    assert r["deadman_ms"]["p50"] >= MANUAL_TTL_S * 1e3  # never zeroed before the command expired
    assert r["targets"]["estop_ms"] == 0 and r["targets"]["deadman_ms"] == 150.0
    assert r["verdicts"]["estop_latch"] is False and r["verdicts"]["estop_answer"] is False
    assert safety.exit_code(r, check=False) == 0  # the bench ran: 0 without --check
    # every blocker was in place: the flood was sent and the export was read
    blockers = r["blockers"]
    assert blockers["sent"] > 0 and blockers["exports"] >= 1 and blockers["stalled_held"]
    assert len(r["load_average"]) == 2
    text = safety.report(r)
    assert "MISS" in text and text.count("max ≤ 0 ms") == 2


def result(latch: float, quiet_p99: float, busy_p99: float, deadman: float) -> dict[str, Any]:
    def figure(p99: float) -> dict[str, float]:
        return {"n": 3, "p50": p99 / 2, "p99": p99, "max": p99}

    return {
        "estop_latch_ms": figure(latch), "estop_answer_ms": figure(latch),
        "loop_quiet_ms": figure(quiet_p99), "loop_busy_ms": figure(busy_p99),
        "deadman_ms": figure(deadman),
    }  # fmt: skip


def test_each_verdict_is_its_figure_against_its_target() -> None:
    met = safety.verdicts(result(100.0, 2.0, 4.0, 150.0), TARGETS)  # every figure at its bound
    assert all(met.values()), met
    missed = safety.verdicts(result(100.1, 2.0, 4.1, 150.1), TARGETS)
    assert not any(missed.values()), missed
    r = result(1.0, 2.0, 4.1, 1.0)  # only the loop misses
    r["verdicts"] = safety.verdicts(r, TARGETS)
    assert (safety.exit_code(r, check=True), safety.exit_code(r, check=False)) == (1, 0)


def test_the_bench_rejects_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "safety", "--presses", "0"]) == 2
    assert "--presses" in capsys.readouterr().err
