"""Scene JSON (ARCHITECTURE.md contract): validation and conversion to a planning Problem.

Pixel units, image coordinates (x right, y down).  2D obstacles are circles
``{"x", "y", "r", "inflate"}``; 3D scenes give points three coordinates and obstacles a
``z`` (spheres).  The safety radius is ``r + robot_radius + inflate`` (paper Eq. 2 and the
supplementary inflation ``r_i' = r_i + δ(i)``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from planners.types import Problem

Coord = Annotated[float, Field(allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]


class SceneError(ValueError):
    """A scene file that cannot be used; the message is one line."""


class ObstacleModel(BaseModel):
    model_config = ConfigDict(extra="forbid")

    x: Coord
    y: Coord
    z: Coord | None = None
    r: NonNeg
    inflate: NonNeg = 0.0


class SceneModel(BaseModel):
    """One planning scene as stored in JSON."""

    model_config = ConfigDict(extra="forbid")

    width: Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
    height: Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
    depth: Annotated[float, Field(gt=0.0, allow_inf_nan=False)] | None = None
    robot_radius: NonNeg = 0.0
    start: list[Coord]
    goal: list[Coord]
    obstacles: list[ObstacleModel] = Field(default_factory=list)
    waypoints: list[list[Coord]] = Field(default_factory=list)

    @field_validator("start", "goal")
    @classmethod
    def _point(cls, v: list[float]) -> list[float]:
        if len(v) not in (2, 3):
            raise ValueError("a point has 2 or 3 coordinates")
        return v

    @model_validator(mode="after")
    def _consistent_dimension(self) -> SceneModel:
        dim = len(self.start)
        if len(self.goal) != dim:
            raise ValueError("start and goal must have the same number of coordinates")
        if any(len(w) != dim for w in self.waypoints):
            raise ValueError(f"every waypoint must have {dim} coordinates")
        if any((o.z is not None) != (dim == 3) for o in self.obstacles):
            raise ValueError("obstacles need a 'z' exactly when the scene is 3D")
        self._inside_frame()
        return self

    def _inside_frame(self) -> None:
        """Start, goal and every waypoint lie in the frame [0, width] × [0, height]
        (× [0, depth] when a 3D scene gives one): a point off the image is no plan."""
        size = [self.width, self.height] + ([self.depth] if self.depth and self.dim == 3 else [])
        named = [("start", self.start), ("goal", self.goal)]
        named += [(f"waypoints.{k}", w) for k, w in enumerate(self.waypoints)]
        frame = " × ".join(f"{s:g}" for s in size)
        for name, point in named:
            if any(not 0.0 <= c <= s for c, s in zip(point, size, strict=False)):
                where = ", ".join(f"{c:g}" for c in point)
                raise ValueError(f"{name} ({where}) lies outside the {frame} px frame")

    @property
    def dim(self) -> int:
        return len(self.start)

    def safety_radii(self) -> list[float]:
        return [o.r + self.robot_radius + o.inflate for o in self.obstacles]

    def centers(self) -> list[list[float]]:
        if self.dim == 3:
            return [[o.x, o.y, o.z or 0.0] for o in self.obstacles]
        return [[o.x, o.y] for o in self.obstacles]

    def to_problem(self) -> Problem:
        bounds = [self.width, self.height] + ([self.depth] if self.dim == 3 and self.depth else [])
        return Problem.create(
            self.start,
            self.goal,
            self.centers(),
            self.safety_radii(),
            bounds=bounds if len(bounds) == self.dim else None,
            via=self.waypoints,
        )


def _one_line(exc: ValidationError) -> str:
    parts = []
    for err in exc.errors():
        where = ".".join(str(p) for p in err["loc"]) or "scene"
        parts.append(f"{where}: {err['msg']}")
    return "; ".join(parts)


def parse_scene(data: object) -> SceneModel:
    """Validate a decoded JSON value; raises :class:`SceneError` with a one-line reason."""
    try:
        return SceneModel.model_validate(data)
    except ValidationError as exc:
        raise SceneError(f"invalid scene: {_one_line(exc)}") from None


def load_scene(path: str | Path) -> SceneModel:
    """Read and validate a scene JSON file."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise SceneError(f"cannot read scene {p}: {exc.strerror}") from None
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise SceneError(f"{p} is not valid JSON: {exc.msg} (line {exc.lineno})") from None
    except ValueError as exc:
        raise SceneError(f"{p}: {exc}") from None
    return parse_scene(data)


def _reject_constant(name: str) -> float:
    raise ValueError(f"non-finite number {name} is not allowed")


def dump_scene(scene: SceneModel, path: str | Path) -> None:
    """Write a scene as pretty JSON (used for the stored benchmark arenas)."""
    data = scene.model_dump(exclude_none=True)
    Path(path).write_text(json.dumps(data, indent=1) + "\n")
