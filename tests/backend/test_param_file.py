"""The parameter file (``[params]``, what ``parkour tune`` writes): what it sets on the loop's
parameters and the navigator's settings, and one clear line for every bad file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from backend.loop.contract import LoopParams, NavSettings
from backend.loop.controllers import ControllerUnavailable, make_escape
from backend.param_file import ParamFileError, load_params
from models.policy import SHIPPED, load_policy
from models.rl_controller import RLEscapeController


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "best.toml"
    path.write_text(text)
    return path


def test_a_file_sets_what_it_gives_and_leaves_the_rest(tmp_path: Path) -> None:
    path = write(tmp_path, '[params]\nalpha = 5.04\nreplan_every = 1\nplan_window = "all"\n'
                 "frame_budget_ms = 0\nuse_global = false\n")  # fmt: skip
    params = load_params(path)
    base = LoopParams(alpha=6.0, arrival_radius=12.0, frequency=20.0)
    assert params.loop_params(base) == LoopParams(
        alpha=5.04, arrival_radius=12.0, frequency=20.0, use_global=False
    )
    nav = params.nav_settings(NavSettings())
    assert nav == NavSettings(replan_every=1, plan_window=None, frame_budget_ms=None)
    window = load_params(write(tmp_path, "[params]\nplan_window = 300\nrl_filter = false\n"))
    assert window.nav_settings(NavSettings()) == NavSettings(plan_window=300.0, rl_filter=False)
    assert load_params(write(tmp_path, "[params]\n")).loop_params(base) == base


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("[params]\nalpha = 0.5\n", "best.toml: alpha: Input should be greater than or equal to 1"),
        ("[params]\nalpha = nan\n", "best.toml: alpha: Input should be a finite number"),
        ("[params]\nframe_budget_ms = inf\n", "frame_budget_ms: Input should be a finite"),
        ("[params]\narrival_radius = -1\n", "best.toml: arrival_radius: Input should be greater"),
        ("[params]\nreplan = 1\n", "best.toml: replan: Extra inputs are not permitted"),
        ('[params]\nplan_window = "some"\n', "plan_window: Input should be a valid number"),
        ("alpha = 5\n", "best.toml: a parameter file holds one table, [params]"),
        ("[params]\n[other]\n", "best.toml: a parameter file holds one table, [params]"),
        ("[params\n", "best.toml: not valid TOML"),
    ],
)
def test_a_bad_file_is_one_line_naming_the_file_and_the_key(
    tmp_path: Path, text: str, why: str
) -> None:
    with pytest.raises(ParamFileError) as caught:
        load_params(write(tmp_path, text))
    message = str(caught.value)
    assert message.startswith(str(tmp_path)) and why in message and "\n" not in message


def test_a_missing_or_unreadable_file_says_so(tmp_path: Path) -> None:
    with pytest.raises(ParamFileError, match="nope.toml: no such file"):
        load_params(tmp_path / "nope.toml")
    with pytest.raises(ParamFileError, match="cannot be read"):
        load_params(tmp_path)  # a directory
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b"[params]\n# \xe9\n")
    with pytest.raises(ParamFileError, match="not valid TOML"):
        load_params(bad)


def test_a_policy_file_is_the_rl_controllers_weights(tmp_path: Path) -> None:
    weights = tmp_path / "best.npz"
    with np.load(SHIPPED, allow_pickle=False) as shipped:
        arrays = dict(shipped)
    arrays["b2"] = arrays["b2"] + np.eye(9, dtype=np.float32)[3]  # Q of action 3 one higher
    np.savez(weights, **arrays)
    params = load_params(write(tmp_path, f'[params]\npolicy = "{weights}"\n'))
    nav = params.nav_settings(NavSettings())
    assert nav == NavSettings(policy=str(weights))
    escape = make_escape("rl", nav.rl_filter, nav.policy)
    assert isinstance(escape, RLEscapeController) and escape.collision_filter
    obs = np.random.default_rng(0).uniform(-0.2, 0.2, (5, 16)).astype(np.float32)
    for o in obs:  # these weights, not the shipped ones
        diff = escape.policy.q_values(o) - load_policy().q_values(o)
        np.testing.assert_allclose(diff, np.eye(9)[3], atol=1e-4)
    with pytest.raises(ParamFileError, match="best.toml: policy: no such weights file"):
        load_params(write(tmp_path, f'[params]\npolicy = "{tmp_path / "gone.npz"}"\n'))
    with pytest.raises(ControllerUnavailable, match="rl controller is unavailable"):
        make_escape("rl", True, str(tmp_path / "gone.npz"))
