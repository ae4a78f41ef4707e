// @ts-check
// The replay's overlays: what the operator saw live, drawn over the recorded frame by the live
// view's own code (overlay.js `drawOverlay`), from what the run recorded: the filed telemetry
// row at the frame (GET /api/runs/ID/telemetry/SEQ: robot, escape case, obstacles, and the
// planned path and escape zone where the recording has them), the run's targets and waypoints,
// γ and R from its parameters, and from its events the targets and waypoints reached so far
// and the inflation δ set during the run.  Also the run's events as markers on the timeline.

import { drawOverlay, obstaclesOf, robotOf } from "./overlay.js";
import { markerFor } from "./plots.js";

const KEEP_ROWS = 256; // filed rows cached for scrubbing back and forth

/** Where an object-fit: contain picture lies in its box: {left, top, width, height} [CSS px]. */
export function containRect(boxW, boxH, picW, picH) {
  if (!(boxW > 0 && boxH > 0 && picW > 0 && picH > 0)) return { left: 0, top: 0, width: 0, height: 0 };
  const k = Math.min(boxW / picW, boxH / picH);
  const [width, height] = [picW * k, picH * k];
  return { left: (boxW - width) / 2, top: (boxH - height) / 2, width, height };
}

/** Frame px → canvas CSS px for a picture shown at `rect` of a frame `frameW` px wide. */
export function frameTransform(rect, frameW) {
  const scale = frameW > 0 ? rect.width / frameW : 0;
  return { scale, toScreen: (x, y) => [rect.left + x * scale, rect.top + y * scale] };
}

/** Inflation δ [px] by obstacle id at time `t` [epoch s], from the run's set_inflation events. */
export function inflationAt(events, t) {
  const out = {};
  for (const e of events) {
    const d = e.data || {};
    if (e.t > t) break;
    if (e.kind === "control" && d.action === "set_inflation" && d.obstacle != null) {
      out[String(d.obstacle)] = Number(d.delta) || 0;
    }
  }
  return out;
}

/** How many events of `kind` happened by `t` [epoch s] (events sorted by time). */
export function countBy(events, kind, t) {
  let n = 0;
  for (const e of events) {
    if (e.t > t) break;
    if (e.kind === kind) n += 1;
  }
  return n;
}

/**
 * The state `drawOverlay` draws, at one filed row of `run` (events sorted by time).  Targets
 * reached come from the row itself (its `target_index`, the navigator's, counts them; every one
 * once it has arrived), so they match the frame exactly; waypoints, visited before the first
 * target, from the run's waypoint_reached events (an event is logged just after its frame).
 */
export function replayState(run, row, events) {
  const t = row.t_capture;
  const targets = run.targets || [];
  const waypoints = run.waypoints || [];
  const index = row.mode === "arrived" ? targets.length
    : row.target_index ?? countBy(events, "target_reached", t);
  const reached = Math.min(targets.length, index);
  const visited = reached > 0 ? waypoints.length : countBy(events, "waypoint_reached", t);
  return {
    server: { params: run.params || {}, targets, waypoints, inflation: inflationAt(events, t),
      state: row.state },
    telemetry: row,
    robot: robotOf(row),
    reached: { targets: reached, waypoints: Math.min(waypoints.length, visited) },
    pending: [],
    inflatePreview: null,
  };
}

/** What the overlay shows at this row, and what the recording does not hold. */
export function inventory(state) {
  const row = state.telemetry;
  const { targets, waypoints, params, inflation } = state.server;
  const zones = obstaclesOf(row).length;
  const drawn = {
    seq: row.seq, robot: Boolean(state.robot), targets: targets.length,
    reached: state.reached.targets, waypoints: waypoints.length,
    waypointsReached: state.reached.waypoints, zones, inflated: Object.keys(inflation).length,
    gamma: params.arrival_radius ?? null, R: params.robot_radius ?? null,
    path: Array.isArray(row.path) ? row.path.length : null,
    escape: row.case && row.case !== "none" ? row.case : null,
  };
  const missing = [];
  if (!Array.isArray(row.path)) missing.push("the planned path");
  if (!zones && (row.n_obstacles || 0) > 0) missing.push("the safety zones (filed before obstacles were)");
  if (row.case && row.case !== "none" && !("escape_zone" in row)) missing.push("the zone that triggered the escape");
  missing.push("inflation δ set before the run started");
  return { drawn, missing };
}

/** The run's events as timeline marks: {t [epoch s], rel [s], frac 0–1, kind, label, text}. */
export function timelineMarks(events, t0, total) {
  const out = [];
  for (const e of events) {
    const m = markerFor(e);
    if (!m) continue;
    const rel = m.t - t0;
    if (rel < -0.5 || rel > total + 0.5) continue;
    const clamped = Math.max(0, Math.min(total, rel));
    out.push({ t: m.t, rel: clamped, frac: total > 0 ? clamped / total : 0, kind: m.kind,
      label: m.label, text: `${e.message} at ${clamped.toFixed(1)} s` });
  }
  return out;
}

/**
 * Rows for marks laid out left to right ({l, r} [px], sorted by l): each goes on the first row
 * whose last mark ends `gap` px before it, so no mark hides another.
 */
export function stackRows(spans, gap = 2) {
  const ends = [];
  return spans.map(({ l, r }) => {
    let row = ends.findIndex((end) => end + gap <= l);
    if (row < 0) row = ends.length;
    ends[row] = r;
    return row;
  });
}

function legendText({ drawn, missing }) {
  const parts = [drawn.robot ? "robot" : "robot (not tracked here)",
    `${drawn.targets} target${drawn.targets === 1 ? "" : "s"}${drawn.gamma != null ? ` with γ = ${drawn.gamma} px` : ""}`
      + ` (${drawn.reached} reached)`,
    `${drawn.waypoints} waypoint${drawn.waypoints === 1 ? "" : "s"} (${drawn.waypointsReached} reached)`];
  if (drawn.zones) parts.push(`${drawn.zones} safety zones (R = ${drawn.R ?? "?"} px${drawn.inflated ? `, ${drawn.inflated} inflated` : ""})`);
  if (drawn.path) parts.push(`the planned path (${drawn.path} points)`);
  if (drawn.escape) parts.push(`escape ${drawn.escape.replace("_", " ")}`);
  return `Overlays from the recording: ${parts.join(", ")}. Not in this recording: ${missing.join("; ")}.`;
}

/** Draws the overlay of the filed row at a frame seq over the replay picture (newest wins). */
export class ReplayOverlay {
  /** canvas over `img`; `frameSize` [w, h] camera px; `legend`: an element for the legend. */
  constructor({ canvas, img, run, events, frameSize, legend }) {
    /** @type {HTMLCanvasElement} */
    this.canvas = canvas;
    /** @type {HTMLImageElement} */
    this.img = img;
    this.run = run;
    /** @type {number[]} [width, height] [px] */
    this.frameSize = frameSize;
    /** @type {HTMLElement} */
    this.legend = legend;
    this.events = [...events].sort((a, b) => a.t - b.t);
    this.rows = new Map();
    this.want = null;
    this.inflight = false;
    this.row = null;
    this.dead = false;
    this.resize = new ResizeObserver(() => this.draw());
    this.resize.observe(img.hidden ? canvas : img);
  }

  /** Show the overlay of the filed row at (or before) frame `seq`. */
  show(seq) {
    if (seq == null || this.dead) return;
    this.want = seq;
    if (!this.inflight) this.fetchLoop();
  }

  async fetchLoop() {
    this.inflight = true;
    try {
      while (this.want !== null && !this.dead) {
        const seq = this.want;
        this.want = null;
        const row = await this.load(seq);
        if (row && this.want === null) {
          this.row = row;
          this.draw();
        }
      }
    } finally {
      this.inflight = false;
    }
  }

  async load(seq) {
    if (this.rows.has(seq)) return this.rows.get(seq);
    let res;
    try {
      res = await fetch(`/api/runs/${this.run.id}/telemetry/${seq}`);
    } catch {
      return null; // server away: the next move retries
    }
    if (!res.ok) {
      this.canvas.dataset.error = `telemetry at frame ${seq}: HTTP ${res.status}`;
      return null;
    }
    const row = await res.json();
    this.rows.set(seq, row);
    if (this.rows.size > KEEP_ROWS) this.rows.delete(this.rows.keys().next().value);
    return row;
  }

  /** The canvas's box [CSS px]: over the image as shown, else the frame's aspect (no archive). */
  box() {
    const { img, canvas } = this;
    const [fw, fh] = this.frameSize;
    if (img.hidden) {
      const w = canvas.parentElement.clientWidth;
      const h = Math.min(420, (w * fh) / fw);
      canvas.parentElement.style.minHeight = `${h}px`;
      return { left: 0, top: 0, w, h, pic: containRect(w, h, fw, fh) };
    }
    if (!img.naturalWidth) return null; // the first frame is still on its way
    const [w, h] = [img.clientWidth, img.clientHeight];
    return { left: img.offsetLeft, top: img.offsetTop, w, h,
      pic: containRect(w, h, img.naturalWidth, img.naturalHeight) };
  }

  draw() {
    const { canvas, row } = this;
    const box = row && !this.dead ? this.box() : null;
    if (!box) return;
    const dpr = window.devicePixelRatio || 1;
    Object.assign(canvas.style, { left: `${box.left}px`, top: `${box.top}px`, width: `${box.w}px`,
      height: `${box.h}px` });
    canvas.width = Math.max(1, Math.round(box.w * dpr));
    canvas.height = Math.max(1, Math.round(box.h * dpr));
    const ctx = canvas.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, box.w, box.h);
    const t = frameTransform(box.pic, this.frameSize[0]);
    const state = replayState(this.run, row, this.events);
    const live = drawOverlay(ctx, t, state) || {};
    const inv = inventory(state);
    canvas.dataset.drawn = JSON.stringify({ ...inv.drawn, live, scale: t.scale });
    canvas.dataset.seq = String(row.seq);
    delete canvas.dataset.error;
    if (this.legend) this.legend.textContent = legendText(inv);
  }

  destroy() {
    this.dead = true;
    this.resize.disconnect();
  }
}
