"""A chosen parameter set against the defaults on scenes no choice saw: both play the same
held-out families and seeds, paired episode by episode, and the exact McNemar test (a
binomial test on the discordant pairs) says whether the difference in collision-free arrival
is more than chance.  ``parkour tune`` compares its winner so; ``parkour sweep`` its best
configuration, when the sweep file has a ``[heldout]`` table.

``score`` is the tuner's objective: collision-free arrival rate − 10⁻⁴ · (mean frames to
target of the collision-free arrivals ÷ frame budget), so that arrival decides and time to
target only breaks ties (one more arrival is worth at least 1/n > 10⁻⁴).
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from backend.batch.executor import Executor
from backend.batch.jobs import EpisodeJob, EpisodeOutcome, resolved_params, run_episode
from backend.batch.spec import SceneSet, SweepSpec
from backend.batch.sweep import config_id, make_job
from backend.param_file import dump_params

TIE_WEIGHT = 1e-4


def play(controller: str, point: Mapping[str, Any], scenes: SceneSet) -> list[EpisodeJob]:
    """The jobs of one parameter set on a scene set, by scenario then seed."""
    return [make_job(s, controller, point, seed) for s in scenes.scenarios
            for seed in scenes.seeds.values()]  # fmt: skip


def score(outcomes: list[EpisodeOutcome]) -> dict[str, float]:
    """Collision-free arrival rate ``cfa``, mean frames to target ``ttt`` of those, and the
    tuned ``score``."""
    ok = [o for o in outcomes if o.collision_free_arrival]
    rate = len(ok) / len(outcomes)
    budget = max(int(o.params["max_frames"]) for o in outcomes)
    ttt = float(np.mean([o.frames_to_target for o in ok])) if ok else float(budget)
    return {"cfa": rate, "ttt": ttt, "score": rate - TIE_WEIGHT * ttt / budget}


@dataclass(frozen=True, slots=True)
class HeldOut:
    """Both parameter sets' :func:`score` on the held-out scenes, the discordant pairs (held-out
    episodes only one of them got through collision-free) and McNemar's exact p."""

    chosen: dict[str, Any]
    defaults: dict[str, Any]
    chosen_score: dict[str, float]
    default_score: dict[str, float]
    only_chosen: int
    only_default: int
    p_value: float
    episodes: int
    scenes: dict[str, Any] = field(default_factory=dict)  # the SceneSet played, as JSON

    def played(
        self, chosen: Mapping[str, Any], defaults: Mapping[str, Any], scenes: SceneSet
    ) -> bool:
        """Whether this is the comparison of ``chosen`` and ``defaults`` on ``scenes`` (a rerun
        of a finished sweep reuses it; files from before ``scenes`` was kept never match)."""
        same = dict(chosen) == self.chosen and dict(defaults) == self.defaults
        return same and self.scenes == scenes.model_dump(mode="json")

    def markdown(self, scenes: SceneSet, label: str) -> list[str]:
        """The report's lines: the scenes, a table of both, the pairs and p."""
        first = scenes.seeds.first

        def row(name: str, s: dict[str, float]) -> str:
            return f"| {name} | {s['cfa']:.3f} | {s['ttt']:.1f} |"

        return [
            f"Held-out: {scenes.scenarios} × seeds {first}…{first + scenes.seeds.count - 1} "
            f"({self.episodes} paired episodes).", "",
            "| | collision-free arrival | mean frames to target |", "|---|---|---|",
            row(label, self.chosen_score), row("defaults", self.default_score), "",
            f"Discordant pairs: {self.only_chosen} only the {label}, {self.only_default} only "
            f"the defaults; exact McNemar p = {self.p_value:.3g}.", "",
        ]  # fmt: skip


def compare(
    ex: Executor,
    controller: str,
    chosen: Mapping[str, Any],
    defaults: Mapping[str, Any],
    scenes: SceneSet,
) -> HeldOut:
    """Play ``chosen`` and ``defaults`` on ``scenes`` and compare them, pair by pair."""
    from scipy.stats import binomtest

    a = ex.map(run_episode, play(controller, chosen, scenes))
    b = ex.map(run_episode, play(controller, defaults, scenes))
    pairs = [(x.collision_free_arrival, y.collision_free_arrival)
             for x, y in zip(a, b, strict=True)]  # fmt: skip
    only_a = sum(x and not y for x, y in pairs)
    only_b = sum(y and not x for x, y in pairs)
    p = binomtest(only_a, only_a + only_b).pvalue if only_a + only_b else 1.0
    return HeldOut(dict(chosen), dict(defaults), score(a), score(b), only_a, only_b, float(p),
                   len(pairs), scenes.model_dump(mode="json"))  # fmt: skip


def best_point(spec: SweepSpec, rows: list[dict[str, Any]], controller: str) -> dict[str, Any]:
    """The parameter set of ``spec`` (fixed ∪ swept) whose episodes in ``rows`` have the
    highest collision-free arrival pooled over the sweep's families, ties broken by fewer
    mean frames to target; ValueError when no row is the controller's."""
    by_config: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        by_config[r["config_id"]].append(r)
    best: tuple[tuple[float, float], dict[str, Any]] | None = None
    for point in spec.points():
        ids = {
            config_id(resolved_params(make_job(s, controller, point, 0))) for s in spec.scenarios
        }
        episodes = [r for cid in sorted(ids) for r in by_config.get(cid, [])]
        if not episodes:
            continue
        ok = [r for r in episodes if r["reached"] and r["collision_free"]]
        ttt = float(np.mean([r["frames_to_target"] for r in ok])) if ok else math.inf
        key = (-len(ok) / len(episodes), ttt)
        if best is None or key < best[0]:
            best = (key, point)
    if best is None:
        raise ValueError(f"the sweep {spec.name} has no episode of controller {controller}")
    return best[1]


HELDOUT_FILE = "heldout.json"


def write_heldout(out: Path, held: Mapping[str, HeldOut]) -> None:
    """``OUT/heldout.json`` and, per controller, the best configuration as ``best-C.toml``."""
    (out / HELDOUT_FILE).write_text(
        json.dumps({c: asdict(h) for c, h in held.items()}, indent=1) + "\n"
    )
    for controller, h in held.items():
        note = f"parkour sweep: the best configuration of {controller} (see report.md)"
        (out / f"best-{controller}.toml").write_text(dump_params(h.chosen, note))


def read_heldout(out: Path) -> dict[str, HeldOut] | None:
    """What :func:`write_heldout` wrote, if anything."""
    path = out / HELDOUT_FILE
    if not path.exists():
        return None
    return {c: HeldOut(**h) for c, h in json.loads(path.read_text()).items()}


def heldout_lines(spec: SweepSpec, held: Mapping[str, HeldOut] | None) -> list[str]:
    """The report's held-out section (none without ``[heldout]`` or before it ran)."""
    scenes = spec.heldout_scenes()
    if scenes is None or not held:
        return []
    lines: list[str] = []
    for controller, h in held.items():
        swept = {k: v for k, v in h.chosen.items() if k not in h.defaults}
        lines += [
            f"## Held out: the best configuration of `{controller}` against the defaults", "",
            "Best (collision-free arrival pooled over the sweep's families, ties: time to "
            "target): " + ", ".join(f"`{k}={v}`" for k, v in sorted(swept.items())) + "; "
            f"`best-{controller}.toml`.", "",
            *h.markdown(scenes, "best"),
        ]  # fmt: skip
    return lines
