"""One closed-loop episode as a batch job: a typed, picklable :class:`EpisodeJob` in, a flat
:class:`EpisodeOutcome` out (one Parquet row of ``parkour sweep``).

:func:`run_episode` is the only place a batch job touches the scenarios: it resolves the job's
parameters against the scenario's own settings (AGP α, arrival radius γ [px], wall grid g [px],
frame budget) and the navigator's (:class:`backend.scenarios.types.NavSettings`), runs
:func:`backend.scenarios.episode.run_scenario` and flattens the result.  It runs the same in
this process or in a Ray worker, so the outcome depends on the job alone, not on where it ran.
The timing columns (per-frame navigator time, episode wall time) are the exception; with a
CPU budget per frame (``frame_budget_ms``) the outcome itself depends on the machine's speed,
so deterministic comparisons set it to none.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any, Literal

import numpy as np

from backend.scenarios.report import CSV_FIELDS

DriverMode = Literal["oracle", "pipeline"]

#: Scenario settings a job may override (fields of :class:`ScenarioSpec`).
SCENARIO_PARAMS = ("alpha", "arrival_radius", "wall_grid")
#: The DQN controller's own settings: the rule (and no controller) ignore them.
RL_PARAMS = ("rl_filter", "policy")

#: Log-spaced upper edges [ms] of the per-frame time histogram (0.01 ms … 10 s, 20 bins a
#: decade), so that the percentiles of many episodes can be pooled exactly to a bin (≈ 12 %).
HIST_EDGES_MS = np.logspace(-2, 4, 121)


def nav_params() -> tuple[str, ...]:
    """The navigator settings a job may set: every field of ``NavSettings``."""
    from backend.scenarios.types import NavSettings

    return tuple(f.name for f in fields(NavSettings))


@dataclass(frozen=True, slots=True)
class EpisodeJob:
    """One seeded episode of one configuration.

    ``scenario`` a name of :data:`backend.scenarios.registry.SCENARIOS`; ``controller`` none,
    rule or rl; ``use_global`` False is local-only; ``veto`` the navigator's collision veto;
    ``max_frames`` None keeps the scenario's budget; ``scenario_params`` overrides
    :data:`SCENARIO_PARAMS`, ``nav_params`` the fields of ``NavSettings``.
    """

    scenario: str
    seed: int
    controller: str = "rule"
    use_global: bool = True
    veto: bool = True
    mode: DriverMode = "oracle"
    max_frames: int | None = None
    scenario_params: Mapping[str, float] = field(default_factory=dict)
    nav_params: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class EpisodeOutcome:
    """What one episode did, with every effective parameter (see :func:`run_episode`).

    ``params`` the resolved parameters (scenario, controller, …, α, γ, g, navigator fields);
    ``frames_to_target`` None when it did not arrive; ``min_clearance`` [px] None when no
    obstacle was ever seen; ``nav_ms_*`` per-frame navigator wall time [ms] (planning +
    escape), ``nav_ms_hist`` its counts in the bins of :data:`HIST_EDGES_MS`; ``cpu_ms_max``
    the navigator's thread CPU time [ms]; ``episode_s`` the episode's wall time [s].
    """

    seed: int
    params: Mapping[str, Any]
    reached: bool
    collision_free: bool
    targets_reached: int
    frames: int
    frames_to_target: int | None
    collisions: int
    wall_collisions: int
    contact_frames: int
    path_length: float
    min_clearance: float | None
    nav_ms_p50: float
    nav_ms_p99: float
    nav_ms_max: float
    nav_ms_hist: tuple[int, ...]
    cpu_ms_max: float
    episode_s: float

    @property
    def collision_free_arrival(self) -> bool:
        return self.reached and self.collision_free

    def outcome(self) -> dict[str, Any]:
        """The deterministic part: everything but the timings."""
        return {k: getattr(self, k) for k in OUTCOME_FIELDS}

    def row(self) -> dict[str, Any]:
        """One flat record: parameters, then outcome and timing columns."""
        timing = {k: getattr(self, k) for k in TIMING_FIELDS}
        return {**self.params, **self.outcome(), **timing}


#: A run's outcome columns: the same as ``parkour sim``'s runs.csv.
OUTCOME_FIELDS = CSV_FIELDS
TIMING_FIELDS = ("nav_ms_p50", "nav_ms_p99", "nav_ms_max", "nav_ms_hist", "cpu_ms_max", "episode_s")


def resolved_params(job: EpisodeJob) -> dict[str, Any]:
    """Every parameter the episode runs with: the job's overrides over the scenario's and
    the navigator's defaults (raises KeyError for an unknown scenario or parameter)."""
    from dataclasses import asdict

    from backend.scenarios.registry import get_scenario
    from backend.scenarios.types import NavSettings

    spec = get_scenario(job.scenario)
    unknown = set(job.scenario_params) - set(SCENARIO_PARAMS)
    unknown |= set(job.nav_params) - set(nav_params())
    if unknown:
        raise KeyError(f"unknown parameters {sorted(unknown)}")
    scene = {k: job.scenario_params.get(k, getattr(spec, k)) for k in SCENARIO_PARAMS}
    nav = {**asdict(NavSettings()), **job.nav_params}
    return {
        "scenario": job.scenario,
        "controller": job.controller,
        "use_global": job.use_global,
        "veto": job.veto,
        "mode": job.mode,
        "max_frames": job.max_frames or spec.max_frames,
        **scene,
        **nav,
    }


def run_episode(job: EpisodeJob) -> EpisodeOutcome:
    """Run ``job`` (raises ``ControllerUnavailable`` for rl without its weights)."""
    from backend.loop.contract import Controller
    from backend.scenarios.episode import run_scenario
    from backend.scenarios.registry import get_scenario
    from backend.scenarios.types import NavSettings, RunConfig

    params = resolved_params(job)
    spec = replace(get_scenario(job.scenario), **{k: params[k] for k in SCENARIO_PARAMS})
    nav = NavSettings(**{k: params[k] for k in nav_params()})
    cfg = RunConfig(
        Controller(job.controller), job.use_global, job.mode, params["max_frames"], job.veto, nav
    )
    t0 = time.perf_counter()
    r = run_scenario(spec, job.seed, cfg)
    elapsed = time.perf_counter() - t0
    nav_ms = np.asarray(r.stage_ms.get("nav", []), dtype=np.float64)
    p50, p99, peak = _percentiles(nav_ms)
    return EpisodeOutcome(
        seed=job.seed,
        params=params,
        reached=r.reached,
        collision_free=r.collision_free,
        targets_reached=r.targets_reached,
        frames=r.frames,
        frames_to_target=r.frames_to_target,
        collisions=r.collisions,
        wall_collisions=r.wall_collisions,
        contact_frames=r.contact_frames,
        path_length=float(r.path_length),
        min_clearance=float(r.min_clearance) if np.isfinite(r.min_clearance) else None,
        nav_ms_p50=p50,
        nav_ms_p99=p99,
        nav_ms_max=peak,
        nav_ms_hist=histogram(nav_ms),
        cpu_ms_max=max(r.stage_ms.get("navigator_cpu", [0.0])),
        episode_s=elapsed,
    )


def _percentiles(ms: np.ndarray) -> tuple[float, float, float]:
    if len(ms) == 0:
        return 0.0, 0.0, 0.0
    p50, p99 = np.percentile(ms, [50, 99])
    return float(p50), float(p99), float(ms.max())


def histogram(ms: Sequence[float] | np.ndarray) -> tuple[int, ...]:
    """Counts of ``ms`` per bin of :data:`HIST_EDGES_MS` (bin i: edge[i-1] < t ≤ edge[i]; the
    first bin takes everything up to 0.01 ms, the last everything above 10 s)."""
    index = np.searchsorted(HIST_EDGES_MS, np.asarray(ms, dtype=np.float64), side="left")
    counts = np.bincount(np.minimum(index, len(HIST_EDGES_MS) - 1), minlength=len(HIST_EDGES_MS))
    return tuple(int(c) for c in counts)


def pooled_quantile(hist: np.ndarray, q: float) -> float:
    """The ``q`` quantile of pooled histogram counts, as its bin's upper edge [ms]."""
    total = int(hist.sum())
    if total == 0:
        return 0.0
    k = int(np.searchsorted(np.cumsum(hist), q * total, side="left"))
    return float(HIST_EDGES_MS[min(k, len(HIST_EDGES_MS) - 1)])
