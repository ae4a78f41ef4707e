"""Protocol files: TOML and JSON load into the same spec, every wrong field is named, and the
rig check finds points outside the frame."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from backend.experiments.spec import (
    ANY_PROTOCOL,
    MAX_RUNS,
    FlowProtocol,
    NearestRobot,
    OnFailure,
    PreviousRobot,
    ProtocolFileError,
    ProtocolSpec,
    SpeedProtocol,
    TrialParams,
    describe,
    load_protocol,
)
from backend.loop.contract import Controller, LoopParams
from backend.settings import REPO_ROOT

EXAMPLE = REPO_ROOT / "docs" / "examples" / "protocol.toml"


def test_the_example_loads_with_its_rules_and_defaults() -> None:
    spec = load_protocol(EXAMPLE)
    assert isinstance(spec, ProtocolSpec)  # no kind: a list of trials
    assert spec.n_repeats == 15 and len(spec.trials) == 3
    first, second, third = spec.trials
    assert first.robot == NearestRobot(at=(60.0, 60.0)) and second.robot == PreviousRobot()
    assert (first.on_failure, first.retries) == (OnFailure.RETRY, 1)
    assert first.stop.max_collisions == 3 and second.stop.lost_robot_frames == 50
    assert third.robot == PreviousRobot() and third.flow_ul_min is None  # the defaults
    assert not spec.uses_flow() and spec.problems((2000, 2000)) == []


def test_json_and_toml_give_the_same_spec(tmp_path: Path) -> None:
    spec = load_protocol(EXAMPLE)
    path = tmp_path / "p.json"
    path.write_text(spec.model_dump_json())
    assert load_protocol(path) == spec


@pytest.mark.parametrize(
    ("trial", "where"),
    [
        ({"targets": []}, ("trials", 0, "targets")),
        ({"targets": [[1, 1]], "repeats": 0}, ("trials", 0, "repeats")),
        ({"targets": [[1, 1]], "rest_s": -1}, ("trials", 0, "rest_s")),
        ({"targets": [[1, 1]], "on_failure": "again"}, ("trials", 0, "on_failure")),
        ({"targets": [[1, 1]], "robot": {"rule": "random"}}, ("trials", 0, "robot")),
        ({"targets": [[1, 1]], "stop": {"time_limit_s": 0}}, ("trials", 0, "stop", "time_limit_s")),
        ({"targets": [[1, 1]], "params": {"frequency": 500}},
         ("trials", 0, "params", "frequency")),
        ({"targets": [[1, 1]], "controller": "dqn"}, ("trials", 0, "controller")),
        ({"targets": [[1, 1]], "flow_ul_min": float("nan")}, ("trials", 0, "flow_ul_min")),
        ({"targets": [[1, 1]], "colour": "red"}, ("trials", 0, "colour")),
    ],
)  # fmt: skip
def test_a_wrong_field_is_named(trial: dict[str, object], where: tuple[object, ...]) -> None:
    with pytest.raises(ValidationError) as info:
        ProtocolSpec.model_validate({"name": "x", "trials": [trial]})
    assert tuple(info.value.errors()[0]["loc"])[: len(where)] == where


def test_a_protocol_is_bounded() -> None:
    trial = {"targets": [[1, 1]], "repeats": 1000}
    with pytest.raises(ValidationError, match=f"at most {MAX_RUNS}"):
        ProtocolSpec.model_validate({"name": "x", "trials": [trial] * 11})
    with pytest.raises(ValidationError):
        ProtocolSpec.model_validate({"name": "", "trials": [trial]})


def test_points_outside_the_frame_are_each_named() -> None:
    spec = ProtocolSpec.model_validate({"name": "x", "trials": [
        {"targets": [[10, 10], [400, 10]], "waypoints": [[10, -1]]},
        {"robot": {"rule": "nearest", "at": [0, 300]}, "targets": [[399.5, 299.5]]},
    ]})  # fmt: skip
    assert spec.problems((400, 300)) == [
        "trials[0].targets[1]: (400, 10) is outside the 400×300 px frame",
        "trials[0].waypoints[0]: (10, -1) is outside the 400×300 px frame",
        "trials[1].robot.at: (0, 300) is outside the 400×300 px frame",
    ]


def test_files_that_cannot_be_used_say_why(tmp_path: Path) -> None:
    with pytest.raises(ProtocolFileError, match="No such file"):
        load_protocol(tmp_path / "none.toml")
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    with pytest.raises(ProtocolFileError, match="not valid json"):
        load_protocol(bad)
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps({"name": "x", "trials": [{"targets": [[1, 1]], "repeats": "a"}]}))
    with pytest.raises(ProtocolFileError, match=r"trials\.0\.repeats: Input should be"):
        load_protocol(wrong)


@given(
    frequency=st.none() | st.floats(0.1, 100.0),
    radius=st.none() | st.floats(0.1, 500.0),
    controller=st.none() | st.sampled_from(list(Controller)),
)
def test_trial_params_change_only_what_they_name(
    frequency: float | None, radius: float | None, controller: Controller | None
) -> None:
    base = LoopParams(loop_targets=True, amplitude=3.0)
    params = TrialParams(frequency=frequency, robot_radius=radius).applied_to(base, controller)
    assert params.frequency == (base.frequency if frequency is None else frequency)
    assert params.robot_radius == (base.robot_radius if radius is None else radius)
    assert params.controller == (base.controller if controller is None else controller)
    assert params.amplitude == 3.0 and params.loop_targets is False  # a repeat must end


@pytest.mark.parametrize("name", ["speed", "flow"])
def test_the_example_characterisations_load_as_their_kind(name: str) -> None:
    spec = load_protocol(REPO_ROOT / "docs" / "examples" / f"{name}.toml")
    assert isinstance(spec, SpeedProtocol if name == "speed" else FlowProtocol)
    assert spec.kind == name and spec.problems((2000, 2000)) == []
    assert spec.n_steps == (10 if name == "speed" else 5 * 3)
    assert spec.problems((50, 50))[0].startswith("robot.at: ")


def test_a_file_without_kind_is_a_list_of_trials_and_an_unknown_kind_is_named() -> None:
    trials = ANY_PROTOCOL.validate_python({"name": "x", "trials": [{"targets": [[1, 1]]}]})
    assert isinstance(trials, ProtocolSpec) and trials.kind == "trials"
    with pytest.raises(ValidationError) as bad:
        ANY_PROTOCOL.validate_python({"kind": "sped", "name": "x"})
    assert "'trials', 'speed', 'flow'" in describe(bad.value)


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ({"kind": "speed", "frequencies_hz": [10, 20]}, "frequencies_hz: List should have"),
        ({"kind": "speed", "frequencies_hz": [10, 20, 20]}, "frequencies must be distinct"),
        ({"kind": "speed", "frequencies_hz": [10, 20, 101]}, "frequencies_hz.2: Input should"),
        ({"kind": "speed", "frequencies_hz": [1, 2, 3], "frames": 2}, "frames: Input should be"),
        ({"kind": "flow", "rates_ul_min": [0, 0]}, "2 or more distinct flow rates"),
        ({"kind": "flow", "rates_ul_min": [0, -1]}, "flow rates must lie in [0, 10000]"),
        ({"kind": "flow", "rates_ul_min": [0, 1], "frequencies_hz": [40, 40]}, "distinct"),
        ({"kind": "flow", "rates_ul_min": [0, 1], "targets": [[1, 1]]}, "targets: Extra inputs"),
    ],
)  # fmt: skip
def test_a_bad_characterisation_names_the_field_without_its_kind(
    body: dict[str, object], message: str
) -> None:
    with pytest.raises(ValidationError) as bad:
        ANY_PROTOCOL.validate_python({"name": "x", **body})
    text = describe(bad.value)
    assert message in text and not text.startswith(("speed.", "flow."))
