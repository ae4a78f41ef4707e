"""Flow fields for the simulated world: fluid velocity at query points [px/frame].

Three models (issue "Simulated world": uniform or Poiseuille flow advects cells and robot):

* :class:`UniformFlow` — one constant vector everywhere.
* :class:`PoiseuilleChannel` — plane Poiseuille flow in a straight channel of half-width h:
  ``u(d) = 1.5 ū (1 − (d/h)²)`` along the channel axis, d the distance from the axis, ū the
  mean (flux-averaged) speed; zero outside the channel.
* :class:`CentrelineFlow` — for curved or branching phantoms: the same parabolic profile, taken
  across the *local* width and directed along the tangent of the nearest centreline sample.
  Each sample carries its own half-width and mean speed, so a bifurcation can conserve flux
  (ū_daughter = ū_parent · w_parent / (2 w_daughter)).  This is a kinematic approximation,
  not a Stokes solution: near junctions and sharp bends the true field would differ.

All fields are the *depth-averaged* in-plane velocity.  How strongly it advects a body is the
body's business: cells are passive tracers (coupling 1), a bead rolling on the floor feels the
much slower near-wall fluid (see :mod:`hardware.sim.robot`, ``flow_coupling``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

FloatArray = NDArray[np.float64]

__all__ = ["CentrelineFlow", "FlowField", "NoFlow", "PoiseuilleChannel", "UniformFlow"]


@runtime_checkable
class FlowField(Protocol):
    """Fluid velocity at (N, 2) points [px] → (N, 2) [px/frame]."""

    def velocity(self, points: FloatArray) -> FloatArray: ...


@dataclass(frozen=True, slots=True)
class NoFlow:
    """Quiescent fluid."""

    def velocity(self, points: FloatArray) -> FloatArray:
        return np.zeros((len(np.atleast_2d(points)), 2))


@dataclass(frozen=True, slots=True)
class UniformFlow:
    """Constant flow ``(ux, uy)`` [px/frame] everywhere."""

    u: tuple[float, float]

    def velocity(self, points: FloatArray) -> FloatArray:
        return np.broadcast_to(np.asarray(self.u, float), (len(np.atleast_2d(points)), 2)).copy()


@dataclass(frozen=True, slots=True)
class PoiseuilleChannel:
    """Plane Poiseuille flow in a straight channel through ``origin`` along ``direction`` [rad].

    ``half_width`` h [px]; ``mean_speed`` ū [px/frame]; peak speed on the axis is 1.5 ū.
    """

    origin: tuple[float, float]
    direction: float
    half_width: float
    mean_speed: float

    def velocity(self, points: FloatArray) -> FloatArray:
        p = np.atleast_2d(np.asarray(points, float)) - np.asarray(self.origin)
        t = np.array([np.cos(self.direction), np.sin(self.direction)])
        d = np.abs(p @ np.array([-t[1], t[0]]))
        speed = 1.5 * self.mean_speed * np.clip(1.0 - (d / self.half_width) ** 2, 0.0, None)
        return speed[:, None] * t[None, :]


@dataclass(frozen=True)
class CentrelineFlow:
    """Parabolic profile across the local width, along the nearest centreline tangent.

    ``samples`` (M, 2) centreline points [px] spaced ≲ 2 px, ``tangents`` (M, 2) unit flow
    directions, ``half_width`` (M,) [px], ``mean_speed`` (M,) [px/frame].
    """

    samples: FloatArray
    tangents: FloatArray
    half_width: FloatArray
    mean_speed: FloatArray
    _tree: cKDTree = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_tree", cKDTree(np.asarray(self.samples, float)))

    def velocity(self, points: FloatArray) -> FloatArray:
        p = np.atleast_2d(np.asarray(points, float))
        if len(p) == 0:
            return np.zeros((0, 2))
        d, idx = self._tree.query(p)
        h = self.half_width[idx]
        speed = 1.5 * self.mean_speed[idx] * np.clip(1.0 - (d / h) ** 2, 0.0, None)
        return speed[:, None] * self.tangents[idx]

    def scaled(self, factor: float) -> CentrelineFlow:
        """Same geometry with every mean speed multiplied by ``factor``."""
        return CentrelineFlow(
            self.samples, self.tangents, self.half_width, self.mean_speed * factor
        )
