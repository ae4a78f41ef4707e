import argparse
import json
from pathlib import Path

import pytest

from backend.cli.errors import UsageError
from benchmarks import planners as bench
from benchmarks._ompl_peers import parse_method, peer_methods


def _args(tmp_path: Path, **kw: object) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    argv = ["--runs", "2", "--arenas", "10", "--out", str(tmp_path), "--json"]
    args = parser.parse_args(argv + ["--methods", "optimal", "wastar", "rrt"])
    for k, v in kw.items():
        setattr(args, k, v)
    return args


def test_json_rows_contract_and_outputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert bench.run(_args(tmp_path)) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 3 * 2
    keys = {"arena", "obstacles", "method", "run", "length", "elapsed_ms", "valid"}
    assert all(set(r) == keys | {"ratio_to_optimal"} for r in rows)
    assert all(r["arena"] == "arena_10" and r["obstacles"] == 10 and r["valid"] for r in rows)
    optimal = [r for r in rows if r["method"] == "optimal"]
    assert all(r["ratio_to_optimal"] == pytest.approx(1.0) for r in optimal)
    assert all(r["ratio_to_optimal"] >= 1.0 - 1e-12 for r in rows)
    rrt = sorted((r for r in rows if r["method"] == "rrt"), key=lambda r: r["run"])
    assert [r["run"] for r in rrt] == [0, 1]
    written = {p.name for p in tmp_path.iterdir()}
    assert {"runs.csv", "report.md", "fig3a_examples.png", "fig3f_aggregate.png"} <= written
    assert "| 10 | wastar | 2/2 |" in (tmp_path / "report.md").read_text()


def test_unknown_method_and_bad_arena_are_usage_errors(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="unknown method"):
        bench.run(_args(tmp_path, methods=["dijkstra"]))
    with pytest.raises(UsageError, match="--arenas"):
        bench.run(_args(tmp_path, arenas=[15]))
    with pytest.raises(UsageError, match="cannot join --address"):  # the executor's own check
        bench.run(_args(tmp_path, workers=1, address="127.0.0.1:6379"))


def test_ompl_method_names_round_trip() -> None:
    names = peer_methods()
    assert names[0] == "ompl-rrtconnect" and len(names) == 1 + 3 * 3
    assert parse_method("ompl-informed-rrtstar-0.05s") == ("informed-rrtstar", 0.05)
    assert parse_method("ompl-bitstar-1s") == ("bitstar", 1.0)
    with pytest.raises(ValueError):
        parse_method("ompl-prm-1s")
