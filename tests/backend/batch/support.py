"""Small sweeps for the batch tests: a few seeds of a short frame budget, no CPU budget per
frame (so that outcomes depend on the seed alone, not on how busy the machine is)."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa

from backend.batch.jobs import TIMING_FIELDS
from backend.batch.spec import SweepSpec
from backend.batch.store import SCHEMA
from models.presets import TrainPreset

TINY = """
name = "tiny"
scenarios = ["dense-fixed-target"]
controllers = ["rule", "none"]
seeds = {{ first = 0, count = {count} }}
[fixed]
max_frames = 40
frame_budget_ms = 0
[grid]
alpha = [4.0, 8.0]
"""

#: One configuration of the tiny sweep, for the tests that run it more than once.
SINGLE = """
name = "single"
scenarios = ["dense-fixed-target"]
controllers = ["rule"]
seeds = {{ first = 0, count = {count} }}
[fixed]
max_frames = 25
frame_budget_ms = 0
"""

#: The columns that must agree between two runs of the same cells (everything but timings).
OUTCOME_COLUMNS = [n for n in SCHEMA.names if n not in TIMING_FIELDS]


def write_spec(folder: Path, text: str, name: str = "spec.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def tiny(count: int = 2, text: str = TINY) -> SweepSpec:
    import tomllib

    return SweepSpec.model_validate(tomllib.loads(text.format(count=count)))


#: One stored episode row as pyarrow's ``to_pylist`` gives it (the Python types of SCHEMA).
Row = dict[str, str | int | float | bool | list[int] | None]


def _cell_id(row: Row) -> str:
    cell_id = row["cell_id"]
    assert isinstance(cell_id, str)
    return cell_id


def outcome_rows(table: pa.Table) -> list[Row]:
    rows: list[Row] = table.select(OUTCOME_COLUMNS).to_pylist()
    return sorted(rows, key=_cell_id)


def tiny_recipe(name: str = "tiny") -> TrainPreset:
    """A DQN recipe that trains in seconds: 600 steps, an evaluation every 200 on 5 episodes."""
    return TrainPreset(
        name=name,
        total_steps=600,
        n_envs=2,
        buffer_size=2_000,
        batch_size=32,
        learning_starts=100,
        target_update_interval=100,
        eval_every=200,
        eval_episodes=5,
        net_arch=(16, 16),
    )
