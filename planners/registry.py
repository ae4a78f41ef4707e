"""Planner names → factories, imported lazily so that a CLI call loads only what it uses.

Every planner module exposes ``make(options: PlannerOptions) -> Planner``.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from planners.types import Planner


@dataclass(frozen=True, slots=True)
class PlannerOptions:
    """Options shared by the CLI and benchmarks; each planner reads the ones it uses.

    ``alpha`` AGP strip factor (paper Eq. 4), ``spacing`` waypoint spacing h [px],
    ``seed`` for the stochastic baselines (PSO, RRT), ``n_planes`` n of AGP 3D (Algorithm 2).
    """

    alpha: float = 6.0
    spacing: float = 10.0
    seed: int = 0
    n_planes: int = 16


PLANNERS: dict[str, str] = {
    "agp": "planners.agp.agp2d",
    "agp-faithful": "planners.agp.faithful",
    "agp3d": "planners.agp.agp3d",
    "optimal": "planners.exact.optimal",
    "wastar": "planners.baselines.wastar",
    "pso": "planners.baselines.pso",
    "rrt": "planners.baselines.rrt",
}


def make_planner(name: str, options: PlannerOptions | None = None) -> Planner:
    """Instantiate the planner called ``name``; raises KeyError for unknown names."""
    if name not in PLANNERS:
        raise KeyError(f"unknown planner {name!r}; choose from {', '.join(PLANNERS)}")
    module = importlib.import_module(PLANNERS[name])
    planner: Planner = module.make(options or PlannerOptions())
    return planner
