"""The firmware core's C++ unit tests (``make -C hardware/firmware test``) as part of pytest."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

FIRMWARE = Path(__file__).resolve().parents[2] / "hardware" / "firmware"


def test_cpp_core_unit_tests_pass() -> None:
    proc = subprocess.run(
        ["make", "-s", "-C", str(FIRMWARE), "test"], capture_output=True, text=True, timeout=110
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = re.search(r"(\d+) tests, (\d+) failed checks", proc.stdout)
    assert summary is not None, proc.stdout
    assert int(summary.group(1)) >= 15 and summary.group(2) == "0"
    assert "FAIL" not in proc.stdout


def test_core_builds_warning_free_as_strict_cpp17() -> None:
    """The core alone compiles with -std=c++17 -Wall -Wextra -Werror -pedantic (no STL)."""
    core = FIRMWARE / "vp_coils" / "src" / "vp_core"
    for source in ("protocol.cpp", "core.cpp", "config.cpp"):
        cmd = ["g++", "-std=c++17", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fsyntax-only"]
        proc = subprocess.run([*cmd, str(core / source)], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
    for header in core.glob("*.h"):
        text = header.read_text()
        assert "#include <vector>" not in text and "#include <string>" not in text
