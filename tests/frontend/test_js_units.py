"""The dashboard's pure ES modules (view transform, frame header, CSV, backoff, replay
timeline) under ``node --test``; the same files the browser loads, no bundler."""

from __future__ import annotations

import shutil
import subprocess

from backend.settings import REPO_ROOT


def test_js_modules_pass_their_node_unit_tests() -> None:
    node = shutil.which("node")
    assert node, "node is needed for the dashboard's npm step and these tests"
    proc = subprocess.run(
        [node, "--test", "tests/frontend/js/"],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "# fail 0" in proc.stdout and "# pass 10" in proc.stdout
