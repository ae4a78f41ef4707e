"""3D scene and plan figure (paper Fig. 2J–K style; matplotlib ``mplot3d``, Agg backend).

Safety spheres are green wireframes (radius r + robot_radius + inflate) around grey
physical spheres; the ideal line S→E is dotted orange; the path's nodes are black squares
and its waypoints a blue line; start red, goal yellow; operator waypoints blue diamonds.
Coordinates are pixels [px] (image x, y and depth z).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from backend.scene_io import SceneModel
from planners.types import FloatArray, Plan

#: Wireframe resolution (meridians × parallels) per sphere.
MESH = (16, 9)


def sphere_mesh(centre: FloatArray, radius: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(x, y, z) grids of a sphere surface for ``plot_wireframe`` [px]."""
    phi = np.linspace(0.0, 2.0 * np.pi, MESH[0])
    theta = np.linspace(0.0, np.pi, MESH[1])
    x = centre[0] + radius * np.outer(np.cos(phi), np.sin(theta))
    y = centre[1] + radius * np.outer(np.sin(phi), np.sin(theta))
    z = centre[2] + radius * np.outer(np.ones_like(phi), np.cos(theta))
    return x, y, z


def draw_scene3d(ax: Any, scene: SceneModel, plan: Plan | None = None, *, title: str = "") -> None:
    """Draw one 3D scene (and optionally a plan) on a matplotlib ``Axes3D``."""
    problem = scene.to_problem()
    if problem.dim != 3:
        raise ValueError("draw_scene3d needs a 3D scene (obstacles with z)")
    for obstacle, centre, safety in zip(
        scene.obstacles, problem.centers, problem.radii, strict=True
    ):
        ax.plot_wireframe(*sphere_mesh(centre, safety), color="tab:green", lw=0.3, alpha=0.5)
        if obstacle.r > 0:
            ax.plot_surface(*sphere_mesh(centre, obstacle.r), color="0.7", alpha=0.35, lw=0)
    s, e = problem.start, problem.goal
    ax.plot(*np.stack([s, e]).T, ":", color="tab:orange", lw=1)
    if len(problem.via):
        ax.scatter(*problem.via.T, marker="D", color="tab:blue", s=20)
    if plan is not None and len(plan.waypoints):
        ax.plot(*plan.waypoints.T, "-", color="tab:blue", lw=1.5)
        ax.scatter(*plan.nodes.T, marker="s", color="k", s=6)
    ax.scatter(*s, color="red", s=40, depthshade=False)
    ax.scatter(*e, color="gold", edgecolors="k", s=40, depthshade=False)
    _limits(ax, scene, problem.centers, problem.radii, np.stack([s, e]))
    ax.set_xlabel("x [px]", fontsize=7)
    ax.set_ylabel("y [px]", fontsize=7)
    ax.set_zlabel("z [px]", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.set_title(title or _title(plan), fontsize=8)


def _limits(
    ax: Any, scene: SceneModel, centres: FloatArray, radii: FloatArray, ends: FloatArray
) -> None:
    """Equal-aspect box: the workspace if it has a depth, else the scene's extent."""
    if scene.depth is not None:
        lo, hi = np.zeros(3), np.array([scene.width, scene.height, scene.depth])
    else:
        pts = np.vstack([ends, centres - radii[:, None], centres + radii[:, None]])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(np.maximum(hi - lo, 1e-9)))


def _title(plan: Plan | None) -> str:
    if plan is None:
        return "scene"
    return f"{plan.planner}: {plan.status}, L={plan.length:.1f} px"


def plot_scene3d(
    scene: SceneModel,
    plan: Plan | None,
    path: str | Path,
    *,
    elev: float = 25.0,
    azim: float = -60.0,
) -> Path:
    """Write a 3D view PNG of ``scene`` (and ``plan``) and return its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d")
    ax.view_init(elev=elev, azim=azim)
    draw_scene3d(ax, scene, plan)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
