"""The service runs with no training stack: torch, stable-baselines3 and tensorboard are blocked
in a fresh interpreter, and the served loop still drives the sim rig with the DQN controller."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

SCRIPT = textwrap.dedent(
    """
    import sys
    for name in ("torch", "stable_baselines3", "tensorboard"):
        sys.modules[name] = None  # any import of them now raises ImportError
    from fastapi.testclient import TestClient
    from backend.service import create_app
    from backend.rig import build_rig
    from backend.settings import Settings

    settings = Settings(data_dir=sys.argv[1], frontend_dir=sys.argv[1])
    with TestClient(create_app(settings, build_rig(settings))) as c:
        op = {"X-Client-Id": "op"}
        assert c.post("/api/lease", json={}, headers=op).status_code == 200
        r = c.put("/api/params", json={"controller": "rl"}, headers=op)
        assert r.status_code == 200, r.text
        print(r.json()["controller"])
    print(sorted(m for m in ("torch", "stable_baselines3", "tensorboard")
                 if sys.modules.get(m) is not None))
    """
)


def test_serve_needs_no_torch_sb3_or_tensorboard(tmp_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(tmp_path)],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["rl", "[]"]
