"""The episode table of a sweep: one Parquet row per episode, written in parts.

``OUT/episodes/part-*.parquet`` together are one table with :data:`SCHEMA`: the sweep's name,
the configuration's id, the cell's id (configuration and seed), every resolved parameter, the
outcome and the timings (units in :class:`backend.batch.jobs.EpisodeOutcome`).  Parts are
written as episodes finish, so an interrupted sweep keeps what it ran, and a rerun reads the
finished cell ids back and skips them (:func:`finished_cells`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

SCHEMA = pa.schema(
    [
        ("sweep", pa.string()),
        ("config_id", pa.string()),
        ("cell_id", pa.string()),
        ("scenario", pa.string()),
        ("controller", pa.string()),
        ("use_global", pa.bool_()),
        ("veto", pa.bool_()),
        ("mode", pa.string()),
        ("max_frames", pa.int64()),
        ("alpha", pa.float64()),
        ("arrival_radius", pa.float64()),
        ("wall_grid", pa.int64()),
        ("replan_every", pa.int64()),
        ("plan_window", pa.float64()),  # null: every zone
        ("frame_budget_ms", pa.float64()),  # null: no budget
        ("rl_filter", pa.bool_()),
        ("policy", pa.string()),  # null: the shipped model
        ("seed", pa.int64()),
        ("reached", pa.bool_()),
        ("collision_free", pa.bool_()),
        ("targets_reached", pa.int64()),
        ("frames", pa.int64()),
        ("frames_to_target", pa.int64()),
        ("collisions", pa.int64()),
        ("wall_collisions", pa.int64()),
        ("contact_frames", pa.int64()),
        ("path_length", pa.float64()),
        ("min_clearance", pa.float64()),
        ("nav_ms_p50", pa.float64()),
        ("nav_ms_p99", pa.float64()),
        ("nav_ms_max", pa.float64()),
        ("nav_ms_hist", pa.list_(pa.int32())),
        ("cpu_ms_max", pa.float64()),
        ("episode_s", pa.float64()),
    ]
)


def episodes_dir(out: Path) -> Path:
    return out / "episodes"


def write_part(out: Path, rows: Sequence[dict[str, Any]]) -> Path | None:
    """Append ``rows`` as one new part file; None when there is nothing to write."""
    if not rows:
        return None
    folder = episodes_dir(out)
    folder.mkdir(parents=True, exist_ok=True)
    n = len(list(folder.glob("part-*.parquet")))
    path = folder / f"part-{n:05d}-{time.time_ns()}.parquet"
    table = pa.Table.from_pylist(list(rows), schema=SCHEMA)
    tmp = path.with_suffix(".tmp")
    pq.write_table(table, tmp)
    tmp.replace(path)  # a part is either whole or absent
    return path


def read_table(out: Path, columns: Sequence[str] | None = None) -> pa.Table:
    """Every part of the sweep in ``out`` as one table (empty with :data:`SCHEMA` if none)."""
    parts = sorted(episodes_dir(out).glob("part-*.parquet"))
    if not parts:
        return SCHEMA.empty_table().select(list(columns) if columns else SCHEMA.names)
    names = list(columns) if columns else SCHEMA.names
    return pa.concat_tables([_read_part(p, names) for p in parts])


def _read_part(path: Path, names: Sequence[str]) -> pa.Table:
    """``names`` of one part; a column added after the part was written (``policy``) reads as
    nulls."""
    have = set(pq.read_schema(path).names)
    table = pq.read_table(path, columns=[n for n in names if n in have])
    for name in names:
        if name not in have:
            kind = SCHEMA.field(name).type
            table = table.append_column(SCHEMA.field(name), pa.nulls(table.num_rows, kind))
    return table.select(list(names))


def finished_cells(out: Path) -> set[str]:
    """The cell ids (configuration and seed) already in the table."""
    return set(read_table(out, ["cell_id"]).column("cell_id").to_pylist())
