"""``agp-faithful``: AGP 2D in its ``faithful`` mode, paper Algorithm 3 as written with its
repairs (:class:`planners.agp.agp2d.Mode`), for the registry (planners.registry)."""

from __future__ import annotations

from planners.agp.agp2d import AGPPlanner, Mode
from planners.registry import PlannerOptions


def make(options: PlannerOptions) -> AGPPlanner:
    """Registry factory: the ``faithful`` mode with the shared options."""
    return AGPPlanner(alpha=options.alpha, spacing=options.spacing, mode=Mode.FAITHFUL)
