"""Motion estimates shared by the trackers: a constant-velocity α–β filter and a
sliding-window least-squares velocity (the paper reports speed over 15 frames).

Time is the frame index; positions [px], velocities [px/frame].
"""

from __future__ import annotations

from collections import deque

import numpy as np


class AlphaBeta:
    """Constant-velocity α–β filter (the steady-state Kalman filter of that model)."""

    def __init__(self, position: tuple[float, float], alpha: float, beta: float) -> None:
        self.x = np.array(position, dtype=np.float64)
        self.v = np.zeros(2)
        self.alpha = alpha
        self.beta = beta

    def predict(self, frames: int = 1) -> np.ndarray:
        """Predicted position ``frames`` ahead [px] (the state is not changed)."""
        return self.x + self.v * frames

    def coast(self, frames: int = 1) -> None:
        """Advance ``frames`` without a measurement."""
        self.x = self.x + self.v * frames

    def update(self, z: tuple[float, float] | np.ndarray, frames: int = 1) -> None:
        """Step ``frames`` ahead (camera frames since the last call) and correct with the
        measurement ``z`` [px]; the velocity stays in [px/frame] across dropped frames."""
        pred = self.x + self.v * frames
        resid = np.asarray(z, dtype=np.float64) - pred
        self.x = pred + self.alpha * resid
        self.v = self.v + self.beta * resid / frames


class WindowVelocity:
    """Least-squares velocity over the last ``window`` measured (frame, position) samples.

    Gaps (unmeasured frames) are allowed: the fit uses the true frame indices.  Running sums
    (frame indices relative to a per-window origin) make ``add`` and ``velocity`` O(1).
    """

    _REBASE = 1 << 20  # frames after which the origin is moved (keeps the sums well scaled)

    def __init__(self, window: int) -> None:
        self._t: deque[int] = deque(maxlen=window)
        self._p: deque[tuple[float, float]] = deque(maxlen=window)
        self._origin = 0
        self._sums = [0.0] * 6  # Σt, Σx, Σy, Σtt, Σtx, Σty

    def add(self, frame: int, position: tuple[float, float]) -> None:
        if not self._t:
            self._origin = frame
        if len(self._t) == self._t.maxlen:
            self._accumulate(self._t[0], self._p[0], -1.0)
        self._t.append(frame)
        self._p.append(position)
        self._accumulate(frame, position, 1.0)
        if frame - self._origin > self._REBASE:
            self._rebase()

    def _accumulate(self, frame: int, p: tuple[float, float], sign: float) -> None:
        t = float(frame - self._origin)
        s = self._sums
        s[0] += sign * t
        s[1] += sign * p[0]
        s[2] += sign * p[1]
        s[3] += sign * t * t
        s[4] += sign * t * p[0]
        s[5] += sign * t * p[1]

    def _rebase(self) -> None:
        self._origin = self._t[0]
        self._sums = [0.0] * 6
        for t, p in zip(self._t, self._p, strict=True):
            self._accumulate(t, p, 1.0)

    def __len__(self) -> int:
        return len(self._t)

    def velocity(self) -> tuple[float, float]:
        """Slope of the position fit [px/frame]; zero with fewer than two samples."""
        n = len(self._t)
        if n < 2:
            return (0.0, 0.0)
        st, sx, sy, stt, stx, sty = self._sums
        var = stt - st * st / n
        if var <= 1e-9:
            return (0.0, 0.0)
        return ((stx - st * sx / n) / var, (sty - st * sy / n) / var)

    def speed(self) -> float:
        """Mean speed over the window [px/frame]."""
        return float(np.hypot(*self.velocity()))

    def clear(self) -> None:
        self._t.clear()
        self._p.clear()
        self._sums = [0.0] * 6

    def restart(self) -> None:
        """Keep only the last sample: the fit starts again from it (a change of motion)."""
        if not self._t:
            return
        frame, position = self._t[-1], self._p[-1]
        self.clear()
        self.add(frame, position)
