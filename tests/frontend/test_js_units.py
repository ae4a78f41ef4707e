"""The dashboard's pure ES modules (view transform, frame header, CSV, backoff, replay
timeline) under ``node --test``; the same files the browser loads, no bundler.

Every top-level ``test("name", …)`` declared in ``tests/frontend/js/*.test.mjs`` must be
reported as passed, by name: a file that fails to load, a test that is skipped, marked todo
or never registered fails here, and so does a test that ran without being declared.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from backend.settings import REPO_ROOT

JS_TESTS = REPO_ROOT / "tests" / "frontend" / "js"
DECLARED = re.compile(r"""^test(?:\.\w+)?\(\s*(["'])((?:\\.|(?!\1).)*)\1""", re.MULTILINE)
# Top-level TAP results only (subtests are indented): "ok 3 - name # SKIP reason".
RESULT = re.compile(r"^(ok|not ok) \d+ - (.*?)(?: # (SKIP|TODO)\b.*)?$", re.MULTILINE)


@dataclass(frozen=True)
class NodeRun:
    passed: list[str]
    failed: list[str]
    skipped: list[str]
    output: str


def declared_tests(directory: Path) -> list[str]:
    """Names of the top-level ``test(...)`` calls in every ``*.test.mjs`` file."""
    names: list[str] = []
    for path in sorted(directory.glob("*.test.mjs")):
        names += [m.group(2) for m in DECLARED.finditer(path.read_text())]
    return names


def run_node_tests(directory: Path) -> NodeRun:
    node = shutil.which("node")
    assert node, "node is needed for the dashboard's npm step and these tests"
    proc = subprocess.run(
        [node, "--test", "--test-reporter=tap", str(directory)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    passed: list[str] = []
    failed: list[str] = []
    skipped: list[str] = []
    for status, raw, directive in RESULT.findall(proc.stdout):
        name = raw.replace("\\#", "#").replace("\\\\", "\\")
        (skipped if directive else passed if status == "ok" else failed).append(name)
    assert (proc.returncode == 0) == (not failed), proc.stdout + proc.stderr
    return NodeRun(passed, failed, skipped, proc.stdout + proc.stderr)


def test_every_declared_js_test_runs_and_passes() -> None:
    declared = declared_tests(JS_TESTS)
    assert declared, f"no test(...) found in {JS_TESTS}/*.test.mjs"
    run = run_node_tests(JS_TESTS)
    assert not run.failed and not run.skipped, run.output
    assert sorted(run.passed) == sorted(declared), run.output


def test_the_count_catches_skipped_unregistered_and_failing_tests(tmp_path: Path) -> None:
    (tmp_path / "a.test.mjs").write_text(
        'import test from "node:test";\n'
        'test("runs # and passes", () => {});\n'
        'test.skip("is skipped", () => {});\n'
        "if (false) {\n"
        'test("is never registered", () => {});\n'
        "}\n"
    )
    (tmp_path / "b.test.mjs").write_text(
        'import test from "node:test";\ntest("fails", () => { throw new Error("no"); });\n'
    )
    declared = declared_tests(tmp_path)
    assert declared == ["runs # and passes", "is skipped", "is never registered", "fails"]
    run = run_node_tests(tmp_path)
    assert run.passed == ["runs # and passes"]
    assert run.skipped == ["is skipped"] and run.failed == ["fails"]
    assert sorted(run.passed) != sorted(declared)  # what the suite test compares
