"""DQN training presets: ``paper`` is Table S2 verbatim; others are documented deviations."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass(frozen=True, slots=True)
class TrainPreset:
    """Hyper-parameters of one training run (SB3 DQN semantics; steps are env transitions)."""

    name: str
    total_steps: int = 1_000_000  # S
    n_envs: int = 8  # n_env, SubprocVecEnv workers
    buffer_size: int = 500_000  # N
    batch_size: int = 256  # B
    learning_starts: int = 5_000  # S_ini
    train_freq: int = 4  # f, in vec-env steps (SB3's "step" unit)
    gradient_steps: int = 1
    target_update_interval: int = 1_000  # K
    gamma: float = 0.99
    exploration_initial_eps: float = 1.0  # ε_0
    exploration_final_eps: float = 0.01  # ε_1
    exploration_fraction: float = 0.4  # α_ε
    learning_rate: float = 1e-4  # λ_0, linearly decayed to 0
    net_arch: tuple[int, ...] = (512, 256)  # A
    eval_every: int = 5_000  # F, env transitions
    eval_episodes: int = 50  # M
    double_q: bool = False
    position_scale_px: float | None = None  # None: paper input; L: positions ×(D_max / L)
    derived_features: bool = False  # append ‖Δ‖, radial, tangential velocity (models.derived)
    notes: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["net_arch"] = list(self.net_arch)
        return out


PAPER = TrainPreset(
    name="paper",
    notes="Table S2 exactly: SB3 DQN, Huber (smooth_l1) loss, Adam, max_grad_norm 10 (SB3 "
    "default), evaluation every 5000 transitions on 50 episodes.",
)

STRONG = TrainPreset(
    name="strong",
    total_steps=120_000,
    exploration_fraction=0.2,
    double_q=True,
    position_scale_px=100.0,
    notes="Double DQN target (online argmax, target value); a fixed input scale multiplying "
    "the position features by D_max/100 px (the paper's Δ/D_max puts a neighbour 80 px away "
    "at ~0.03 while velocities are O(1)); 1.2e5 steps with exploration annealed over the "
    "first 20 % (local episodes last ~2-3 agent steps, so the task is learnt early and 1e6 "
    "steps do not fit ~60 min on 2 shared cores); everything else as in Table S2.",
)

STRONG_DERIVED = TrainPreset(
    name="strong-derived",
    total_steps=120_000,
    exploration_fraction=0.2,
    double_q=True,
    position_scale_px=100.0,
    derived_features=True,
    notes="The strong preset plus a fixed (untrained) layer in front of the Q-network that "
    "appends, per obstacle row of the unchanged 16-dim observation, the distance ‖Δ‖ and "
    "the radial and tangential velocity v·Δ/‖Δ‖, v×Δ/‖Δ‖ (models.derived): 16 → 28 "
    "inputs. The approach speed is what separates the fatal cases (obstacles pushed above "
    "v_c,max by elastic hits); everything else as the strong preset.",
)

PRESETS: dict[str, TrainPreset] = {p.name: p for p in (PAPER, STRONG, STRONG_DERIVED)}
