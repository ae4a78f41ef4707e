// @ts-check
// The active run as the operator follows it: the progress strip (target k of n, elapsed, ETA),
// which targets and waypoints are reached (store slice `progress`, drawn by the overlay and the
// lists), and the outcome of a run that ends while the page watches: a banner and a toast from
// the run record (GET /api/runs/{id}).  A viewer who joins mid-run gets the start time and the
// reached points from the run record and its events.

import { get } from "./api.js";
import { $, esc } from "./dom.js";
import {
  duration, etaSeconds, foldEvent, foldTelemetry, newProgress, outcomeText, remainingPx, targetWords,
} from "./progress.js";
import { toast } from "./toast.js";

const ACTIVE = ["running", "paused", "stopping"];
const ENDS = new Set(["run_complete", "run_stopped", "run_interrupted"]);
const key = (pts) => JSON.stringify(pts || []);

/** Reached counts to draw: only while the targets are still the ones the run had. */
export function reachedShown(s) {
  const p = s.progress;
  const server = s.server || {};
  if (!p || p.targetsKey !== key(server.targets) || p.waypointsKey !== key(server.waypoints)) {
    return { targets: 0, waypoints: 0 };
  }
  return { targets: p.targets, waypoints: p.waypoints };
}

export class RunTracker {
  /** `hooks`: onJoin(runId) when a run is first seen, onOutcome(run) when one ends. */
  constructor(store, hooks = {}) {
    this.store = store;
    this.hooks = hooks;
    this.ended = new Set();
    $("outcome-ok").addEventListener("click", () => ($("outcome-banner").hidden = true));
  }

  patch(progress) {
    if (progress !== this.store.get().progress) this.store.set({ progress });
  }

  /** A run started or is already running when we first hear of it. */
  begin(runId, startedAt, joined) {
    const server = this.store.get().server || {};
    this.patch({ ...newProgress(runId, startedAt), targetsKey: key(server.targets),
      waypointsKey: key(server.waypoints) });
    $("outcome-banner").hidden = true;
    this.hooks.onJoin?.(runId, joined);
    if (joined) this.backfill(runId);
  }

  async backfill(runId) {
    try {
      const [run, events] = await Promise.all([get(`/api/runs/${runId}`),
        get(`/api/runs/${runId}/events?limit=2000`)]);
      const p = this.store.get().progress;
      if (p?.runId !== runId) return;
      this.patch({ ...p, startedAt: run.started_at });
      for (const ev of events) this.onEvent(ev, { replayed: true });
    } catch {
      /* the strip shows what the stream tells */
    }
  }

  /** The link (re)opened: the next state may show a run we did not see start. */
  relink() {
    this.sawState = false;
  }

  onState(server) {
    const p = this.store.get().progress;
    const active = ACTIVE.includes(server.state) && server.run_id != null;
    const joined = !this.sawState; // the first state on this link: the run began unseen
    this.sawState = true;
    if (active && p?.runId !== server.run_id) this.begin(server.run_id, null, joined);
    if (p && p.runId != null && p.runId !== server.run_id && !p.endedAt) this.finish(p.runId);
  }

  onEvent(ev, { replayed = false } = {}) {
    const s = this.store.get();
    if (ev.kind === "run_started" && !replayed && ev.run_id != null && s.progress?.runId !== ev.run_id) {
      this.begin(ev.run_id, ev.t, false);
    } else if (ev.kind === "run_started" && s.progress?.runId === ev.run_id && !s.progress.startedAt) {
      this.patch({ ...s.progress, startedAt: ev.t });
    }
    const cur = this.store.get().progress;
    this.patch(foldEvent(cur, ev, (s.server?.targets || []).length));
    const run = ev.data?.run ?? ev.run_id;
    if (!replayed && ENDS.has(ev.kind) && run != null) this.finish(run);
  }

  onTelemetry(tel, speedUm) {
    this.patch(foldTelemetry(this.store.get().progress, tel, speedUm));
  }

  /** A run ended: fetch its record (retrying while the store still says running). */
  async finish(runId) {
    if (this.ended.has(runId)) return;
    this.ended.add(runId);
    const p = this.store.get().progress;
    if (p?.runId === runId) this.patch({ ...p, endedAt: Date.now() / 1000 });
    for (let attempt = 0; attempt < 10; attempt++) {
      try {
        const run = await get(`/api/runs/${runId}`);
        if (run.status !== "running") return this.announce(run);
      } catch {
        /* retried below */
      }
      await new Promise((r) => setTimeout(r, 300 * (attempt + 1)));
    }
  }

  announce(run) {
    const p = this.store.get().progress;
    if (p?.runId === run.id) {
      this.patch({ ...p, endedAt: run.ended_at, startedAt: p.startedAt ?? run.started_at,
        outcome: { status: run.status, reason: run.reason } });
    }
    const text = outcomeText(run);
    const banner = $("outcome-banner");
    banner.dataset.status = run.status;
    banner.dataset.runId = String(run.id);
    $("outcome-text").textContent = text;
    $("outcome-link").href = `#/runs/${encodeURIComponent(run.id)}`;
    banner.hidden = false;
    toast(text, run.status === "success" ? "info" : "error", 8000);
    this.hooks.onOutcome?.(run);
  }
}

/** The progress strip: target k of n, elapsed, ETA (re-rendered with `now`, 4× a second). */
export function renderProgress(s) {
  const server = s.server || {};
  const p = s.progress;
  const targets = server.targets || [];
  const active = ACTIVE.includes(server.state) && p?.runId === server.run_id && p?.runId != null;
  const strip = $("progress");
  const words = p && (active || p.endedAt) ? targetWords(p, targets.length, active)
    : `${targets.length} target${targets.length === 1 ? "" : "s"} set`;
  const end = active ? Date.now() / 1000 : p?.endedAt;
  const elapsed = p?.startedAt && end ? duration(end - p.startedAt) : "—";
  const um = s.info?.um_per_px ?? s.umPerPx ?? 1;
  const left = active ? remainingPx(s.robot, targets, server.waypoints || [], p) * um : NaN;
  const eta = active ? etaSeconds(left, p.speed) : null;
  const run = p?.runId != null ? `Run ${p.runId}` : "No run yet";
  const parts = [
    ["pg-run", run],
    ["pg-target", words],
    ["pg-elapsed", `elapsed ${elapsed}`],
    ["pg-eta", active ? `ETA ${left === 0 ? "0:00" : eta === null ? "— (not moving)" : `≈ ${duration(eta)}`}` : "ETA —"],
  ];
  const html = parts.map(([id, v]) => `<span id="${id}">${esc(v)}</span>`).join("");
  if (strip.innerHTML !== html) strip.innerHTML = html;
  strip.dataset.active = String(active);
  strip.dataset.k = String(Math.min(p?.targets ?? 0, targets.length));
  strip.dataset.n = String(targets.length);
}
