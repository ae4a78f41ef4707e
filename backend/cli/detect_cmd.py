"""``parkour detect IMAGE [--robot X,Y] [--out annotated.png] [--json] [--auto]``: perceive one
image.

Prints the obstacles (id, centre, safety radius, grid cells) and, with ``--robot``, the
microrobot selected at that click.  ``--auto`` first picks polarity, method, threshold and
smallest area from the image (:func:`backend.vision.auto.auto_segment`, the dashboard's
Segmentation *Auto*) and says what it chose.  Exit 2 with a one-line reason for an unreadable
image, a click outside the frame, no blob at the click, or an image ``--auto`` finds no
objects in.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from backend.cli.errors import EXIT_OK, UsageError


def register(sub: Any) -> None:
    p = sub.add_parser("detect", help="detect obstacles (and the robot) in one image")
    p.add_argument("image", help="image file (any format OpenCV reads)")
    p.add_argument("--robot", metavar="X,Y", help="operator click selecting the microrobot [px]")
    p.add_argument("--out", metavar="PNG", help="write the annotated image here")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--auto",
        action="store_true",
        help="pick polarity, method, threshold and min area from the image (as the dashboard's"
        " Segmentation Auto); --min-area is then the floor and --grid is kept",
    )
    p.add_argument("--polarity", choices=["dark", "bright", "hsv"], default="dark")
    p.add_argument("--method", choices=["fixed", "otsu", "triangle", "adaptive"], default="otsu")
    p.add_argument("--threshold", type=int, default=128, help="level for --method fixed")
    p.add_argument("--grid", type=int, default=24, help="cell side g for walls [px]")
    p.add_argument("--robot-radius", type=float, default=None, help="R [px] (default: measured)")
    p.add_argument("--min-area", type=float, default=30.0, help="smallest blob [px²]")
    p.add_argument(
        "--flat-field",
        type=float,
        default=0.0,
        metavar="PX",
        help="divide the illumination out first, keeping features up to PX [px] (0 = off)",
    )
    p.add_argument("--um-per-px", type=float, default=None, help="scale shown in the HUD")
    p.set_defaults(func=run)


def parse_click(text: str) -> tuple[float, float]:
    """``"X,Y"`` → (x, y) [px]."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise UsageError(f"--robot must be X,Y in pixels, not {text!r}") from None


def run(args: argparse.Namespace) -> int:
    import json

    import cv2
    import numpy as np
    from pydantic import ValidationError

    from backend.vision import Perceiver, VisionError, annotate
    from backend.vision.auto import NoSegmentation
    from backend.vision.tuning import with_settings
    from hardware.protocols import Frame

    click = parse_click(args.robot) if args.robot else None
    try:
        data = np.frombuffer(Path(args.image).read_bytes(), np.uint8)
    except OSError as exc:
        raise UsageError(f"cannot read image {args.image!r}: {exc.strerror}") from None
    decoded = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if decoded is None:
        raise UsageError(f"cannot decode image {args.image!r}")
    image = np.asarray(decoded, np.uint8)
    auto = None
    try:
        config = _config(args)
        if args.auto:
            auto = _auto(image, config)
            config = with_settings(config, auto.settings)
        perceiver = Perceiver(config)
        if click is not None:
            perceiver.select_robot(click)
        result = perceiver.process(Frame(image, 0.0, 0))
    except ValidationError as exc:
        raise UsageError(f"bad option: {exc.errors()[0]['msg']}") from None
    except (VisionError, NoSegmentation) as exc:
        raise UsageError(str(exc)) from None
    if args.out and not cv2.imwrite(args.out, annotate(image, result)):
        raise UsageError(f"cannot write {args.out!r}")
    if args.json:
        extra = {} if auto is None else {"auto": _auto_json(auto)}
        print(json.dumps(result.to_json() | extra))
    else:
        if auto is not None:
            print(_auto_line(auto))
        _print_summary(result)
    return EXIT_OK


def _auto(image: Any, config: Any) -> Any:
    from backend.vision.auto import auto_segment
    from backend.vision.tuning import settings_of

    return auto_segment(image, settings_of(config))


def _auto_json(auto: Any) -> dict[str, Any]:
    c = auto.chosen
    return {
        "settings": auto.settings.model_dump(mode="json"),
        "objects": c.objects,
        "stability": c.stability,
        "contrast": c.contrast,
        "counts": list(c.counts),
    }


def _auto_line(auto: Any) -> str:
    s, c = auto.settings, auto.chosen
    return (
        f"auto: polarity {s.polarity}, method {s.method} (level {s.threshold}), min area"
        f" {s.min_area:g} px²: {c.objects} objects, count stability {c.stability:.2f}"
        f" ({c.counts[0]}/{c.counts[1]}/{c.counts[2]} at level ∓8), contrast {c.contrast:.2f}"
    )


def _config(args: argparse.Namespace) -> Any:
    from backend.vision import CellConfig, PerceptionConfig, RobotConfig, SegmentConfig

    return PerceptionConfig(
        segment=SegmentConfig(
            polarity=args.polarity,
            method=args.method,
            threshold=args.threshold,
            min_area=args.min_area,
            flat_field_px=args.flat_field,
        ),
        cells=CellConfig(g=args.grid),
        robot=RobotConfig(radius=args.robot_radius),
        um_per_px=args.um_per_px,
    )


def _print_summary(result: Any) -> None:
    r = result.robot
    if r.position is not None:
        print(f"robot: ({r.position[0]:.1f}, {r.position[1]:.1f}) radius {r.radius:.1f} px")
    for ob in result.obstacles:
        cells = f", {len(ob.cells)} cells of r={ob.cell_radius:.1f}" if ob.discretised else ""
        cx, cy = ob.center
        print(f"obstacle {ob.id}: centre ({cx:.1f}, {cy:.1f}) safety radius {ob.radius:.1f}{cells}")
    print(f"{len(result.obstacles)} obstacles in {result.timings['total']:.2f} ms")
