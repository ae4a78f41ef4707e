"""The rig config's ``[segmentation]``: the rig's own starting point for the dashboard's
Segmentation panel (values left out keep the software's defaults)."""

from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import ValidationError

from hardware.rig_config import EXAMPLE, RigConfig, load_rig_config


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("PARKOUR_RIG_CONFIG", raising=False)


def test_the_examples_section_parses_and_none_means_the_defaults() -> None:
    seg = load_rig_config(EXAMPLE).segmentation
    assert seg.model_dump(exclude_none=True) == {"polarity": "dark", "method": "otsu"}
    assert RigConfig().segmentation.model_dump(exclude_none=True) == {}


def test_a_bad_value_in_the_file_names_its_key(tmp_path: Path) -> None:
    bad = (('method = "mean"', "method"), ("threshold = 300", "threshold"), ("grid = 1", "grid"),
           ("colour = 3", "colour"), ("flat_field = -1", "flat_field"),
           ("flat_field = inf", "flat_field"))  # fmt: skip
    for line, key in bad:
        path = tmp_path / "rig.toml"
        path.write_text(f"[segmentation]\n{line}\n")
        with pytest.raises(ValidationError, match=key):
            load_rig_config(path)


def test_the_environment_overrides_it(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("PARKOUR_RIG_SEGMENTATION__POLARITY", "bright")
    path = tmp_path / "rig.toml"
    path.write_text('[segmentation]\npolarity = "dark"\nmin_area = 80\nflat_field = 200\n')
    seg = load_rig_config(path).segmentation
    assert (seg.polarity, seg.min_area, seg.flat_field) == ("bright", 80.0, 200.0)
