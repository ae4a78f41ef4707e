"""Runtime DQN inference: a plain numpy MLP with SB3's greedy action, loaded from a safe .npz.

Weights are stored as ``W0, b0, W1, b1, ...`` (torch ``Linear`` layout, W of shape (out, in))
plus a ``meta`` JSON string; loading uses ``allow_pickle=False``, so a file carrying pickled
objects is rejected.  The network is ReLU(…ReLU(x·W0ᵀ + b0)…)·W_Lᵀ + b_L, as SB3's QNetwork,
with x = o·s (an optional fixed ``input_scale`` s, folded into W0) or, when
``meta["features"] == "derived"``, x = :func:`models.derived.derive` (o·s), 28 inputs.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from models.derived import derive

#: The product's escape policy (``strong-derived``, models/MODEL_CARD.md).
SHIPPED = Path(__file__).with_name("escape_dqn.npz")
#: The paper's own recipe (Table S2 verbatim, 10⁶ steps in ``VascularParkour/Escape-v0``).
PAPER_RECIPE = Path(__file__).with_name("escape_dqn_paper.npz")
#: Shipped weights by name (``parkour eval-escape --policy NAME``).
NAMED = {"shipped": SHIPPED, "paper": PAPER_RECIPE}

F32 = NDArray[np.float32]


class QMLP:
    """Q_θ(o, ·) as numpy float32 matmuls; :meth:`act` is argmax_a Q (first max on ties)."""

    def __init__(
        self,
        weights: Sequence[F32],
        biases: Sequence[F32],
        meta: dict[str, Any],
        input_scale: F32 | None = None,
    ):
        if len(weights) != len(biases) or not weights:
            raise ValueError("need one bias per weight matrix")
        self.derived = meta.get("features") == "derived"
        self.input_scale = None if input_scale is None else np.asarray(input_scale, np.float32)
        if self.derived:  # scale, then derive(), then the first layer (no folding possible)
            if self.input_scale is None:
                raise ValueError("derived features need an input_scale")
        elif input_scale is not None:  # fold the fixed input scale into the first layer
            weights = [np.asarray(weights[0]) * np.asarray(input_scale)[None, :], *weights[1:]]
        self.weights = [np.ascontiguousarray(w.T, dtype=np.float32) for w in weights]
        self.biases = [np.asarray(b, dtype=np.float32) for b in biases]
        self.meta = meta
        for w, b in zip(self.weights, self.biases, strict=True):
            if w.ndim != 2 or b.shape != (w.shape[1],):
                raise ValueError("inconsistent layer shapes")

    @property
    def n_inputs(self) -> int:
        """Observation size (16 for the paper's observation)."""
        if self.derived and self.input_scale is not None:
            return int(len(self.input_scale))
        return int(self.weights[0].shape[0])

    @property
    def n_actions(self) -> int:
        return int(self.weights[-1].shape[1])

    def q_values(self, obs: NDArray[Any]) -> F32:
        """Q-values, shape (..., n_actions), for observations of shape (..., n_inputs)."""
        x = np.asarray(obs, dtype=np.float32)
        if self.derived and self.input_scale is not None:
            x = derive(x * self.input_scale)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = x @ w
            x += b
            if i < last:
                np.maximum(x, 0.0, out=x)
        return x

    def act(self, obs: NDArray[Any]) -> int:
        """Greedy action for one observation (SB3 ``predict(deterministic=True)``)."""
        return int(np.argmax(self.q_values(obs)))

    def act_batch(self, obs: NDArray[Any]) -> NDArray[np.int64]:
        return np.argmax(self.q_values(obs), axis=-1).astype(np.int64)


def save_weights(
    path: Path | str,
    weights: Sequence[F32],
    biases: Sequence[F32],
    meta: dict[str, Any],
    input_scale: F32 | None = None,
) -> None:
    """Write layers, optional fixed input scale and JSON metadata (.npz, no pickles)."""
    arrays: dict[str, NDArray[Any]] = {"meta": np.array(json.dumps(meta))}
    if input_scale is not None:
        arrays["input_scale"] = np.asarray(input_scale, dtype=np.float32)
    for i, (w, b) in enumerate(zip(weights, biases, strict=True)):
        arrays[f"W{i}"] = np.asarray(w, dtype=np.float32)
        arrays[f"b{i}"] = np.asarray(b, dtype=np.float32)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    np.savez(Path(path), **arrays)  # type: ignore[arg-type]


def load_policy(path: Path | str = SHIPPED) -> QMLP:
    """Load a :class:`QMLP` from ``path``; raises ValueError on pickles or malformed files."""
    with np.load(Path(path), allow_pickle=False) as data:
        n = sum(1 for k in data.files if k.startswith("W"))
        try:
            weights = [data[f"W{i}"] for i in range(n)]
            biases = [data[f"b{i}"] for i in range(n)]
            meta = json.loads(str(data["meta"])) if "meta" in data.files else {}
            scale = data["input_scale"] if "input_scale" in data.files else None
        except KeyError as exc:
            raise ValueError(f"{path}: missing layer {exc}") from exc
    return QMLP(weights, biases, meta, scale)
