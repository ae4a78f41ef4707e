"""``parkour calibrate speed``: the robot's speed model (slope κ and step-out f_so, paper
Fig. 8D) fitted on the rig at hand, the command issue #17 names.  It is ``parkour characterise
speed`` under the calibration's name: the same sweep through camera → perception → tracking,
the same fit and the same output (``--json``, ``--out DIR``).  The dashboard's Speed model
wizard runs the same sweep on the served rig and keeps the fit for the navigator and the
simulator (``/api/calibration/speed``)."""

from __future__ import annotations

from typing import Any

from backend.cli.characterise_cmd import add_speed


def register(sub: Any) -> None:
    p = sub.add_parser("calibrate", help="calibrate the rig: the robot's speed model (Fig. 8D)")
    kinds = p.add_subparsers(dest="what", required=True, metavar="WHAT")
    add_speed(kinds.add_parser("speed", help="fit slope κ and step-out f_so from a sweep"))
