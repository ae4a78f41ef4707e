"""The hard-camera suite's model (issue #14, item 3): named, composable, seeded perturbations of
the simulated microscope, as one frozen :class:`Perturbations`.

Each field is one perturbation at a stated strength; 0 is off, so ``Perturbations()`` is the
clean camera.  Where each acts, in the order light takes:

* the scene (:func:`hardware.sim.scenes.with_touching`): ``touching`` pairs of cells in contact;
* each cell's look (:mod:`hardware.sim.optics`): ``out_of_focus`` and ``rbc`` fractions of the
  cells drawn out of the focal plane, or as biconcave red blood cells that rotate and tumble;
* the optics (:class:`hardware.sim.optics.Optics`): ``defocus`` blur, ``drift`` and
  ``vignette`` of the illumination; the sensor (:class:`hardware.sim.render.Renderer`): extra
  ``noise``;
* the transport (:class:`hardware.sim.transport.FrameLink`): ``drop`` and ``latency``.

A robot against a vessel wall is a scene (``wall-contact`` in :mod:`hardware.sim.scenes`), not a
field.  Every random draw is keyed by (``seed``, frame or cell index), so a frame is a pure
function of the snapshot, the frame index and the perturbations.

The text form (``parkour sim --perturb``) is ``name=value`` pairs joined by commas, with ``-``
or ``_`` in names: ``defocus=2.5,noise=8,latency=2,drop=0.05``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

__all__ = ["Perturbations"]


@dataclass(frozen=True, slots=True)
class Perturbations:
    """The simulated microscope's perturbations; every field 0 = off.

    ``defocus`` σ [px] of a Gaussian point-spread function over the whole frame;
    ``drift`` amplitude A of the lamp's drift: brightness × (1 + A·sin(2πn/T + φ)), n the frame,
    T = ``drift_period`` [frames], φ from the seed;
    ``vignette`` v: brightness × (1 − v·ρ²/2), ρ² = (2x/W − 1)² + (2y/H − 1)², so the corners
    are darker than the centre by the fraction v;
    ``noise`` σ [gray levels] of extra Gaussian sensor noise;
    ``drop`` probability that a frame never arrives; ``latency`` frames [0–3] between capture
    and delivery;
    ``out_of_focus`` and ``rbc``: fractions of the cells (chosen per cell by the seed) drawn out
    of focus, or as red blood cells; ``touching``: pairs of cells moved into contact;
    ``seed`` of every draw (``parkour sim`` uses the run's seed).
    """

    defocus: float = 0.0
    drift: float = 0.0
    drift_period: float = 250.0
    vignette: float = 0.0
    noise: float = 0.0
    drop: float = 0.0
    latency: int = 0
    out_of_focus: float = 0.0
    rbc: float = 0.0
    touching: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        for name, (low, high) in _RANGES.items():
            value = getattr(self, name)
            if not (math.isfinite(value) and low <= value <= high):
                raise ValueError(f"{_cli(name)} must be in [{low:g}, {high:g}], got {value:g}")
        for name in ("latency", "touching", "seed"):
            if not isinstance(getattr(self, name), int):
                raise ValueError(f"{_cli(name)} must be a whole number")
        if self.seed < 0:
            raise ValueError(f"the perturbations' seed must be ≥ 0, got {self.seed}")

    @classmethod
    def parse(cls, text: str) -> Perturbations:
        """``"defocus=2.5,noise=8"`` → :class:`Perturbations` (ValueError with the reason for an
        unknown name, a repeated name, a value that is not a number, or one out of range)."""
        values: dict[str, float | int] = {}
        for item in filter(None, (part.strip() for part in text.split(","))):
            name, sep, raw = item.partition("=")
            key = name.strip().replace("-", "_")
            if not sep or key not in _RANGES or key == "seed":
                known = ", ".join(_cli(n) for n in _RANGES if n != "seed")
                raise ValueError(f"unknown perturbation {item!r}: use NAME=VALUE with {known}")
            if key in values:
                raise ValueError(f"perturbation {_cli(key)} given twice")
            values[key] = _number(key, raw.strip())
        return cls(**values)  # type: ignore[arg-type]

    @property
    def active(self) -> bool:
        return self.describe() != ""

    def describe(self) -> str:
        """The text form of the fields that differ from the clean camera ('' when clean)."""
        clean = Perturbations()
        names = [f.name for f in fields(self) if f.name != "seed"]
        changed = [n for n in names if getattr(self, n) != getattr(clean, n)]
        return ",".join(f"{_cli(name)}={getattr(self, name):g}" for name in changed)

    def with_seed(self, seed: int) -> Perturbations:
        return replace(self, seed=seed)

    def illumination(self, frame: int) -> float:
        """The lamp's brightness factor 1 + A·sin(2πn/T + φ) at frame ``frame``."""
        if self.drift == 0.0:
            return 1.0
        phase = 2.0 * math.pi * float(self.rng(_PHASE).random())
        return 1.0 + self.drift * math.sin(2.0 * math.pi * frame / self.drift_period + phase)

    def dropped(self, frame: int) -> bool:
        """Whether camera frame ``frame`` is lost (probability ``drop``, fixed by the seed)."""
        return self.drop > 0.0 and float(self.rng(_DROP, frame).random()) < self.drop

    def chosen(self, fraction: float, cell: int, stream: int) -> bool:
        """Whether cell ``cell`` is one of the ``fraction`` picked for look ``stream``."""
        return fraction > 0.0 and float(self.rng(stream, cell).random()) < fraction

    def rng(self, stream: int, *key: int) -> np.random.Generator:
        """A generator for one named draw, keyed by the seed, ``stream`` and ``key``."""
        return np.random.default_rng([self.seed, stream, *key])


#: The draw streams (any distinct constants): one per kind of random choice.
_PHASE, _DROP = 1, 2
OUT_OF_FOCUS, RBC, RBC_MOTION = 3, 4, 5

#: The accepted range of every field (latency up to 3 frames, as issue #14 asks).
_RANGES: dict[str, tuple[float, float]] = {
    "defocus": (0.0, 20.0),
    "drift": (0.0, 0.9),
    "drift_period": (1.0, 1e6),
    "vignette": (0.0, 0.9),
    "noise": (0.0, 64.0),
    "drop": (0.0, 0.9),
    "latency": (0, 3),
    "out_of_focus": (0.0, 1.0),
    "rbc": (0.0, 1.0),
    "touching": (0, 100),
    "seed": (0, 2**63),
}

_WHOLE = ("latency", "touching")


def _cli(name: str) -> str:
    return name.replace("_", "-")


def _number(key: str, raw: str) -> float | int:
    try:
        value = float(raw)
    except ValueError:
        raise ValueError(f"{_cli(key)} needs a number, got {raw!r}") from None
    if key in _WHOLE:
        if not value.is_integer():
            raise ValueError(f"{_cli(key)} must be a whole number, got {raw!r}")
        return int(value)
    return value
