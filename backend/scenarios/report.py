"""Batch summaries and artefacts of ``parkour sim``: the ``--json`` contract, CSV, plots, MP4.

Summary (contract, extended only by adding fields)::

    {"scenario", "controller", "runs", "arrival_rate", "collision_free_arrival_rate",
     "median_frames_to_target", "compute_ms_p50", "compute_ms_p99", "per_run": [...]}

``compute_ms_*`` are per-frame navigator time (global planning + escape controller) [ms] over
every frame of every run (wall clock; p50, p99 and max); ``compute_cpu_ms_*`` the navigator's
thread CPU time, which other processes on a loaded machine do not inflate; ``stage_ms`` adds
per-stage percentiles (in pipeline mode: perception, navigation, annotation, total); in
pipeline mode ``detection`` pools every run's detection figures
(:class:`backend.scenarios.detection.DetectionSummary`) and ``perception`` its perception
errors and the cause of every collision
(:class:`backend.scenarios.perception_error.PerceptionErrorSummary`).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np

from backend.scenarios.detection import DetectionTally
from backend.scenarios.episode import RunResult, _percentiles
from backend.scenarios.perception_error import PerceptionErrorTally

CSV_FIELDS = (
    "seed",
    "reached",
    "collision_free",
    "targets_reached",
    "frames",
    "frames_to_target",
    "collisions",
    "wall_collisions",
    "contact_frames",
    "path_length",
    "min_clearance",
)


def summarise(
    results: Sequence[RunResult], scenario: str, controller: str, **extra: object
) -> dict[str, object]:
    """The ``--json`` summary object (see the module docstring)."""
    n = len(results)
    reached = [r for r in results if r.reached]
    frames = [r.frames_to_target for r in reached if r.frames_to_target is not None]
    nav = [ms for r in results for ms in r.stage_ms.get("nav", [])]
    stages = sorted({k for r in results for k in r.stage_ms})
    pct = _percentiles(nav)
    cpu = _percentiles(ms for r in results for ms in r.stage_ms.get("navigator_cpu", []))
    return {
        "scenario": scenario,
        "controller": controller,
        "runs": n,
        "arrival_rate": len(reached) / n if n else 0.0,
        "collision_free_arrival_rate": sum(r.collision_free for r in reached) / n if n else 0.0,
        "median_frames_to_target": float(np.median(frames)) if frames else None,
        "compute_ms_p50": pct["p50"],
        "compute_ms_p99": pct["p99"],
        "compute_ms_max": pct["max"],
        "compute_cpu_ms_p50": cpu["p50"],
        "compute_cpu_ms_p99": cpu["p99"],
        "compute_cpu_ms_max": cpu["max"],
        **extra,
        "collisions_total": sum(r.collisions + r.wall_collisions for r in results),
        "stage_ms": {
            k: _percentiles(ms for r in results for ms in r.stage_ms.get(k, [])) for k in stages
        },
        **_detection(results),
        **_perception(results),
        "per_run": [r.to_json() for r in results],
    }


def _detection(results: Sequence[RunResult]) -> dict[str, object]:
    """``{"detection": pooled figures}`` when some run scored frames (pipeline mode), else {}."""
    tally = DetectionTally.pooled(r.detection for r in results)
    return {"detection": asdict(tally.summary())} if tally.frames else {}


def _perception(results: Sequence[RunResult]) -> dict[str, object]:
    """``{"perception": pooled errors and collision causes}`` in pipeline mode, else {}."""
    tally = PerceptionErrorTally.pooled([r.perception for r in results])
    return {"perception": asdict(tally.summary())} if tally.frames else {}


def write_outputs(summary: dict[str, object], results: Sequence[RunResult], out: Path) -> None:
    """``summary.json``, ``runs.csv`` and ``traces.json`` (trajectory, distance) in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    with (out / "runs.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_FIELDS, extrasaction="ignore")
        writer.writeheader()
        for r in results:
            writer.writerow(r.to_json())
    traces = {str(r.seed): {"trajectory": r.trajectory, "distance": r.distance} for r in results}
    (out / "traces.json").write_text(json.dumps(traces))


def plot_comparison(
    runs: dict[str, RunResult], path: Path, title: str, targets: np.ndarray | None = None
) -> None:
    """Distance to target vs frame for every controller on one axis (Fig. 6C/D) and the
    trajectories beside it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_d, ax_t) = plt.subplots(1, 2, figsize=(12, 5))
    for label, r in runs.items():
        suffix = f" ({r.collisions} coll.)" if r.collisions else ""
        ax_d.plot(r.distance, label=label + suffix)
        xy = np.asarray(r.trajectory)
        ax_t.plot(xy[:, 0], xy[:, 1], label=label)
    if targets is not None:
        ax_t.scatter(targets[:, 0], targets[:, 1], marker="*", s=150, c="gold", zorder=3)
    ax_d.set_xlabel("frame")
    ax_d.set_ylabel("distance to target [px]")
    ax_d.legend()
    ax_t.set_aspect("equal")
    ax_t.invert_yaxis()
    ax_t.set_xlabel("x [px]")
    ax_t.set_ylabel("y [px]")
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


class VideoSink:
    """Writes BGR frames to an MP4 (OpenCV ``mp4v``); opened on the first frame."""

    def __init__(self, path: Path, fps: float = 25.0, max_side: int = 1024) -> None:
        self.path, self.fps, self.max_side = path, fps, max_side
        self._writer: object | None = None
        self.frames = 0

    def __call__(self, image: np.ndarray) -> None:
        import cv2

        h, w = image.shape[:2]
        scale = min(1.0, self.max_side / max(h, w))
        if scale < 1.0:
            size = (int(w * scale), int(h * scale))
            image = np.asarray(cv2.resize(image, size, interpolation=cv2.INTER_AREA), np.uint8)
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fourcc = cv2.VideoWriter.fourcc(*"mp4v")
            size = (image.shape[1], image.shape[0])
            self._writer = cv2.VideoWriter(str(self.path), fourcc, self.fps, size)
        self._writer.write(image)  # type: ignore[attr-defined]
        self.frames += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()  # type: ignore[attr-defined]
