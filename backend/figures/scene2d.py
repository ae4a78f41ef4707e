"""Scene and plan figure in the style of the paper's Fig. 2A (matplotlib, Agg backend).

Obstacles are grey discs of their physical radius; safety zones are green circles, solid
for obstacles kept by AGP's pruning (blue centre dots) and dashed for pruned ones; the ideal
line S→E is dotted orange; nodes are black squares, waypoints a blue line (an optional
reference plan, e.g. the optimum under AGP, is dashed pink); start red, goal yellow.
Coordinates are image pixels [px] (y down).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from backend.scene_io import SceneModel
from planners.types import Plan


def draw_scene(
    ax: Any,
    scene: SceneModel,
    plan: Plan | None = None,
    *,
    alpha: float = 6.0,
    title: str = "",
    reference: Plan | None = None,
) -> None:
    """Draw one scene and optionally a plan (and a dashed magenta reference plan)."""
    from matplotlib.patches import Circle

    from planners.agp.agp2d import kept_obstacles

    problem = scene.to_problem()
    kept = set(kept_obstacles(problem, alpha).tolist()) if problem.dim == 2 else set()
    for i, obstacle in enumerate(scene.obstacles):
        centre = (obstacle.x, obstacle.y)
        ax.add_patch(Circle(centre, obstacle.r, color="0.75", zorder=1))
        style = "-" if i in kept else "--"
        ax.add_patch(
            Circle(centre, problem.radii[i], fill=False, ec="tab:green", ls=style, lw=0.8, zorder=2)
        )
        if i in kept:
            ax.plot(*centre, ".", color="tab:blue", ms=3, zorder=3)
    s, e = problem.start, problem.goal
    ax.plot([s[0], e[0]], [s[1], e[1]], ":", color="tab:orange", lw=1, zorder=2)
    if len(problem.via):
        ax.plot(problem.via[:, 0], problem.via[:, 1], "D", color="tab:blue", ms=5, zorder=5)
    if reference is not None and len(reference.waypoints):
        w = reference.waypoints
        ax.plot(w[:, 0], w[:, 1], "--", color="tab:pink", lw=1.0, zorder=4)
    if plan is not None and len(plan.waypoints):
        ax.plot(plan.waypoints[:, 0], plan.waypoints[:, 1], "-", color="tab:blue", lw=1.2, zorder=4)
        ax.plot(plan.nodes[:, 0], plan.nodes[:, 1], "s", color="k", ms=2.5, zorder=5)
    ax.plot(*s, "o", color="red", ms=7, zorder=6)
    ax.plot(*e, "o", color="gold", mec="k", ms=7, zorder=6)
    ax.set_xlim(0, scene.width)
    ax.set_ylim(scene.height, 0)  # image coordinates: y grows downwards
    ax.set_aspect("equal")
    ax.set_title(title or _title(plan), fontsize=8)
    ax.tick_params(labelsize=6)


def _title(plan: Plan | None) -> str:
    if plan is None:
        return "scene"
    return f"{plan.planner}: {plan.status}, L={plan.length:.1f} px"


def plot_scene(
    scene: SceneModel, plan: Plan | None, path: str | Path, *, alpha: float = 6.0
) -> Path:
    """Write a single-scene PNG and return its path."""
    return plot_panel([(scene, plan, "")], path, alpha=alpha, columns=1)


def plot_panel(
    items: Sequence[tuple[SceneModel, Plan | None, str]],
    path: str | Path,
    *,
    alpha: float = 6.0,
    columns: int = 3,
    references: Sequence[Plan | None] = (),
) -> Path:
    """Write a grid of scenes (e.g. the six benchmark arenas) to one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = int(np.ceil(len(items) / columns))
    fig, axes = plt.subplots(rows, columns, figsize=(4 * columns, 4 * rows), squeeze=False)
    refs = list(references) + [None] * (len(items) - len(references))
    for ax, (scene, plan, title), ref in zip(axes.flat, items, refs, strict=False):
        draw_scene(ax, scene, plan, alpha=alpha, title=title, reference=ref)
    for ax in list(axes.flat)[len(items) :]:
        ax.axis("off")
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
