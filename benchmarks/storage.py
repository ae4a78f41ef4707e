"""``parkour bench storage``: how fast a run's recordings grow on disk, per hour of run.

The real app serves the simulated rig (the settings' scene; by default the 2000² px dense
field of Fig. 6A) and records one run of ``--seconds`` at camera rate, in loop-targets mode so
that it never ends by arriving.  Every byte goes through the served recording path: the
runner's telemetry and events through the store's writer thread into SQLite, the stream
encoder's JPEGs into the run's frame archive, and its downscaled frames into the video
recorder.  After the run ends and the app has shut down (every sink closed, every video
segment finalised), it reports for the frame archive, the video, the database and the total
the bytes the run added, per frame and per hour of run, with the settings that set them.

The database figure is the growth of its used pages (free pages and the WAL's duplicates are
not counted), so the empty schema is not charged to the run.  The rate per hour is measured at
the loop's real frame rate, which is printed; a machine that cannot hold the camera rate
records fewer frames, so the rate at camera rate (bytes per frame × camera fps) is printed
beside it.  Retention is off for the bench (it would prune the run it measures).
"""

from __future__ import annotations

import argparse
import json
import sqlite3
import tempfile
import time
from pathlib import Path
from typing import Any

HELP = "bytes per hour of run: frame archive, video, database (the served recording path)"
PARTS = ("archive", "video", "db")
HEADERS = {"X-Client-Id": "bench"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=60.0, help="run length [s]")
    parser.add_argument("--seed", type=int, default=0, help="sim scene seed")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from backend.cli.errors import UsageError
    from backend.settings import Settings

    if not 0 < args.seconds <= 3000:
        raise UsageError("need 0 < --seconds ≤ 3000")
    with tempfile.TemporaryDirectory() as tmp:
        # the bench's operator sends no heartbeat: a 1 h lease keeps the run from pausing
        settings = Settings(data_dir=Path(tmp), lease_ttl_s=3600, sim_seed=args.seed, retention="")
        result = summarise(measure(settings, args.seconds))
    print(json.dumps(result) if args.json else report(result))
    return 0


def measure(settings: Any, seconds: float) -> dict[str, Any]:
    """Record one run of ``seconds`` on the sim rig: its length, frames and bytes per part."""
    from fastapi.testclient import TestClient

    from backend.rig import build_sim_rig
    from backend.service import create_app

    rig = build_sim_rig(settings)
    with TestClient(create_app(settings, rig)) as client:
        arm(client, rig.world)
        assert client.app.state.service.store.sync(30)  # type: ignore[attr-defined]
        db_before = used_bytes(settings.db_path)
        r = client.post("/api/runs", json={}, headers=HEADERS)
        r.raise_for_status()
        run_id: int = r.json()["run_id"]
        time.sleep(seconds)
        client.post("/api/runs/current/stop", headers=HEADERS)
    # the lifespan has ended: the sinks are closed and the store has committed everything
    run = _row(settings.db_path, "SELECT * FROM runs WHERE id=?", run_id)
    return {
        "seconds": run["ended_at"] - run["started_at"],
        "exit": f"{run['status']}: {run['reason']}",
        "frames": archived_frames(settings.frames_dir(run_id)),
        "video_frames": video_frames(settings.db_path, run_id),
        "bytes": {
            "archive": tree_bytes(settings.frames_dir(run_id)),
            "video": tree_bytes(settings.video_dir / f"run_{run_id:06d}"),
            "db": used_bytes(settings.db_path) - db_before,
        },
        "settings": used_settings(settings, rig),
    }


def summarise(m: dict[str, Any]) -> dict[str, Any]:
    """Add bytes per hour (at the measured rate and at camera rate) and per frame; each
    total is the sum of its rounded parts."""
    seconds, frames = m["seconds"], max(1, m["frames"])
    camera_fps = m["settings"]["camera_fps"]
    per_hour = {k: round(v * 3600 / seconds) for k, v in m["bytes"].items()}
    per_frame = {k: round(v / frames) for k, v in m["bytes"].items()}
    at_camera = {k: round(v / frames * camera_fps * 3600) for k, v in m["bytes"].items()}
    for table in (m["bytes"], per_hour, per_frame, at_camera):
        table["total"] = sum(table[k] for k in PARTS)
    fps = m["frames"] / seconds
    return m | {"fps": fps, "per_hour": per_hour, "per_frame": per_frame, "at_camera": at_camera}


def report(r: dict[str, Any]) -> str:
    s = r["settings"]
    video = f"{s['video_codec']} at {s['video_fps']:g} fps" if s["video"] else "off"
    lines = [
        f"one {r['seconds']:.1f} s run on the sim rig ({s['scene']} scene, "
        f"{s['frame'][0]}×{s['frame'][1]} px camera at {s['camera_fps']:g} fps), ended "
        f"{r['exit']}",
        f"stream and archive {s['stream'][0]}×{s['stream'][1]} px JPEG q{s['jpeg_quality']} "
        f"(archive max fps {s['archive_max_fps']:g}, 0 = every frame), video {video}",
        f"{r['frames']} frames archived ({r['fps']:.1f} fps), {r['video_frames']} in video",
        f"{'part':<14}{'bytes':>14}{'per frame':>12}{'per hour':>12}{'at camera fps':>16}",
    ]
    names = ("frame archive", "video", "database", "total")
    for k, name in zip((*PARTS, "total"), names, strict=True):
        lines.append(
            f"{name:<14}{r['bytes'][k]:>14,}{r['per_frame'][k] / 1e3:>9.1f} kB"
            f"{r['per_hour'][k] / 1e9:>9.2f} GB{r['at_camera'][k] / 1e9:>13.2f} GB"
        )
    return "\n".join(lines)


def arm(client: Any, world: Any) -> None:
    """Lease, robot, and two targets visited in a loop (the start and the scene's goal)."""
    start = [float(v) for v in world.robot.pos]
    goal = [float(v) for v in world.targets[0].pos]
    client.post("/api/lease", json={}, headers=HEADERS).raise_for_status()
    params = client.get("/api/params").json()
    r = client.put("/api/params", json={**params, "loop_targets": True}, headers=HEADERS)
    r.raise_for_status()
    r = client.post("/api/robot", json={"x": start[0], "y": start[1]}, headers=HEADERS)
    r.raise_for_status()
    targets = {"points": [goal, start]}
    client.put("/api/targets", json=targets, headers=HEADERS).raise_for_status()


def used_settings(settings: Any, rig: Any) -> dict[str, Any]:
    width, height = rig.frame_size
    scale = min(1.0, settings.stream_max_width / width)
    return {
        "scene": settings.sim_scene,
        "frame": [width, height],
        "stream": [round(width * scale), round(height * scale)],
        "jpeg_quality": settings.jpeg_quality,
        "camera_fps": rig.fps,
        "archive_max_fps": settings.frame_archive_max_fps,
        "video": settings.record_video,
        "video_codec": settings.video_codec,
        "video_fps": settings.video_fps,
        "video_segment_frames": settings.video_segment_frames,
    }


def tree_bytes(directory: Path) -> int:
    return sum(p.stat().st_size for p in directory.rglob("*") if p.is_file())


def used_bytes(db_path: Path) -> int:
    """The database's used pages [bytes], as a reader sees it (WAL included)."""
    db = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)
    try:
        pages = db.execute("PRAGMA page_count").fetchone()[0]
        free = db.execute("PRAGMA freelist_count").fetchone()[0]
        size: int = db.execute("PRAGMA page_size").fetchone()[0]
        return int((pages - free) * size)
    finally:
        db.close()


def archived_frames(directory: Path) -> int:
    from backend.recording.frame_archive import FrameArchiveReader

    return FrameArchiveReader(directory).refresh() if directory.exists() else 0


def video_frames(db_path: Path, run_id: int) -> int:
    query = "SELECT COALESCE(SUM(n_frames), 0) AS n FROM video_segments WHERE run_id=?"
    return int(_row(db_path, query, run_id)["n"])


def _row(db_path: Path, query: str, *params: Any) -> dict[str, Any]:
    db = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)
    db.row_factory = sqlite3.Row
    try:
        return dict(db.execute(query, params).fetchone())
    finally:
        db.close()
