"""``parkour sweep``: expand a :class:`~backend.batch.spec.SweepSpec` into cells, run the
unfinished ones on an :class:`~backend.batch.executor.Executor` and append their rows.

A *configuration* is one scenario, one controller and one parameter set; its id is a hash of
its resolved parameters (:func:`backend.batch.jobs.resolved_params`), so the same settings get
the same id in every sweep and on every machine.  A *cell* is one configuration at one seed,
and it is the unit of resumption: a rerun of the same file skips every cell already in the
table.  Cells run in order of configuration, then seed.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from backend.batch.executor import Executor
from backend.batch.jobs import (
    RL_PARAMS,
    SCENARIO_PARAMS,
    EpisodeJob,
    EpisodeOutcome,
    resolved_params,
    run_episode,
)
from backend.batch.spec import SweepSpec
from backend.batch.store import finished_cells, write_part

RUN_PARAMS = ("use_global", "veto", "mode", "max_frames")


@dataclass(frozen=True, slots=True)
class Cell:
    """One configuration at one seed."""

    config_id: str
    cell_id: str
    job: EpisodeJob


@dataclass(frozen=True, slots=True)
class SweepRun:
    """What one invocation did: cells in the sweep, skipped (already done), run, wall time [s]."""

    cells: int
    skipped: int
    ran: int
    wall_s: float


def make_job(scenario: str, controller: str, point: Mapping[str, Any], seed: int) -> EpisodeJob:
    """The job of one parameter set (names of :class:`backend.batch.spec.Params`) at ``seed``;
    ``plan_window = "all"`` and ``frame_budget_ms = 0`` become the navigator's None."""
    p = dict(point)
    if p.get("plan_window") == "all":
        p["plan_window"] = None
    if p.get("frame_budget_ms") == 0:
        p["frame_budget_ms"] = None
    if controller != "rl":  # settings it ignores: one configuration, played once
        for k in RL_PARAMS:
            p.pop(k, None)
    run = {k: p.pop(k) for k in RUN_PARAMS if k in p}
    scene = {k: p.pop(k) for k in SCENARIO_PARAMS if k in p}
    return EpisodeJob(scenario, seed, controller, **run, scenario_params=scene, nav_params=p)


#: Parameters added after sweeps were stored: at their default (None) they stay out of the
#: id, so those sweeps' configurations keep theirs and resume.
LATER_PARAMS = ("policy",)


def config_id(params: Mapping[str, Any]) -> str:
    """A stable 12-hex id of resolved parameters (the seed excluded)."""
    kept = {k: v for k, v in sorted(params.items())
            if k != "seed" and not (k in LATER_PARAMS and v is None)}  # fmt: skip
    key = json.dumps(kept, sort_keys=True)
    return hashlib.sha1(key.encode()).hexdigest()[:12]


def plan_cells(spec: SweepSpec) -> list[Cell]:
    """Every cell of the sweep, by configuration then seed (duplicates removed)."""
    cells: dict[str, Cell] = {}
    for scenario in spec.scenarios:
        for controller in spec.controllers:
            for point in spec.points():
                cid = config_id(resolved_params(make_job(scenario, controller, point, 0)))
                for seed in spec.seed_list():
                    job = make_job(scenario, controller, point, seed)
                    cells.setdefault(f"{cid}:{seed}", Cell(cid, f"{cid}:{seed}", job))
    return list(cells.values())


def row(spec_name: str, cell: Cell, outcome: EpisodeOutcome) -> dict[str, Any]:
    return {
        "sweep": spec_name,
        "config_id": cell.config_id,
        "cell_id": cell.cell_id,
        **outcome.row(),
    }


def run_sweep(
    spec: SweepSpec,
    out: Path,
    executor: Executor,
    *,
    progress: bool = True,
    flush_every: int = 25,
    flush_s: float = 30.0,
) -> SweepRun:
    """Run the cells of ``spec`` not yet in ``out``; rows are written every ``flush_every``
    episodes or ``flush_s`` seconds, and whatever finished before an error or Ctrl-C."""
    from tqdm import tqdm

    t0 = time.perf_counter()
    cells = plan_cells(spec)
    done = finished_cells(out)
    todo = [c for c in cells if c.cell_id not in done]
    bar = tqdm(
        total=len(cells),
        initial=len(cells) - len(todo),
        desc=spec.name,
        unit="ep",
        disable=not progress,
        file=sys.stderr,
        smoothing=0.05,
    )
    pending: list[dict[str, Any]] = []
    last = time.monotonic()
    try:
        for index, outcome in executor.imap_unordered(run_episode, [c.job for c in todo]):
            pending.append(row(spec.name, todo[index], outcome))
            bar.update()
            if len(pending) >= flush_every or time.monotonic() - last > flush_s:
                write_part(out, pending)
                pending, last = [], time.monotonic()
    finally:
        write_part(out, pending)
        bar.close()
    return SweepRun(len(cells), len(cells) - len(todo), len(todo), time.perf_counter() - t0)
