// @ts-check
// Live plots over the last N seconds: distance to target [µm], speed [µm/s], per-stage loop
// time [ms], rates [fps] and the coil pairs' peak currents [A] (telemetry `currents`: the
// field the coils hold through the rig's coil model, field tests included).  Samples are kept
// as rows; a null row goes between two samples more than GAP_S apart or of different runs, so
// no line bridges an idle gap.  A viewer who joins mid-run gets the run's stored telemetry
// (`backfill`) before the first live sample, and events (target reached, escape, E-stop, run
// start/end) are vertical markers on every plot.

import { makeChart, MARKERS } from "./charts.js";
import { num } from "./csv.js";
import { reachedNumber } from "./progress.js";

const KEEP_S = 300;
export const GAP_S = 1.5;
/** Stage series visible at first (the others are one legend click away). */
export const MAIN_STAGES = ["pipeline", "perception", "navigate", "coils"];
const END_KINDS = new Set(["run_complete", "run_stopped", "run_interrupted"]);

/** True when no line may join samples `a` and `b` ({t [s], run}). */
export function isGap(a, b, maxGapS = GAP_S) {
  return Boolean(a) && (b.t - a.t > maxGapS || (a.run ?? null) !== (b.run ?? null));
}

/** Insert a null row between neighbours that `isGap` separates; `rows` sorted by t. */
export function withGaps(rows, maxGapS = GAP_S) {
  const out = [];
  for (const r of rows) {
    const prev = out[out.length - 1];
    if (prev && !prev.gap && isGap(prev, r, maxGapS)) out.push({ t: (prev.t + r.t) / 2, gap: true });
    out.push(r);
  }
  return out;
}

/** The marker an event deserves on the plots ({t, kind, label}), or null. */
export function markerFor(ev) {
  const ended = END_KINDS.has(ev.kind) || (ev.data?.run != null && /\bended\b/.test(ev.message || ""));
  const kind = ended ? "run_ended" : ev.kind;
  if (!MARKERS[kind] || !Number.isFinite(ev.t)) return null;
  const n = reachedNumber(ev.kind, ev.message);
  return { t: ev.t, kind, id: ev.id, label: `${MARKERS[kind].label}${n ?? ""}` };
}

/** A sample row from a telemetry CSV row (`parseCsv`: units stripped; `um`: µm per px). */
export function rowFromCsv(r, um) {
  const stage = {};
  for (const [k, v] of Object.entries(r)) if (k.startsWith("stage.") && v !== "") stage[k.slice(6)] = Number(v);
  const d = num(r.distance);
  const currents = r["currents.x"] === undefined ? null
    : [num(r["currents.x"]), num(r["currents.y"]), num(r["currents.z"])];
  return { t: num(r.t_capture), run: num(r.run_id), distance: d === null ? null : d * um,
    speed: num(r.speed), loopFps: num(r.fps), streamFps: null, stage, currents };
}

const finite = (v) => (Number.isFinite(v) ? v : null);

export class LivePlots {
  constructor(grid, windowSelect) {
    this.grid = grid;
    this.windowS = Number(windowSelect.value);
    windowSelect.addEventListener("change", () => (this.windowS = Number(windowSelect.value)));
    this.rows = [];
    this.markers = [];
    this.stageKeys = [];
    this.shownStages = new Set();
    this.charts = {};
    this.dirty = false;
    this.firstLive = null;
    this.build();
    setInterval(() => this.redraw(), 250);
  }

  box(name) {
    const div = document.createElement("div");
    div.className = "plot";
    div.dataset.plot = name;
    this.grid.append(div);
    return div;
  }

  build() {
    this.charts.distance = makeChart(this.box("distance"), "Distance to target [µm]", ["distance"]);
    this.charts.speed = makeChart(this.box("speed"), "Speed [µm/s]", ["speed"]);
    this.stageBox = this.box("stages");
    this.charts.stages = makeChart(this.stageBox, "Loop stages [ms]", ["—"]);
    this.charts.fps = makeChart(this.box("fps"), "Rate [fps]", ["loop", "stream"]);
    this.charts.currents = makeChart(this.box("currents"), "Coil currents [A]", ["x", "y", "z"]);
  }

  /** One telemetry sample; `speedUm` [µm/s], `distanceUm` [µm], `streamFps` [Hz]. */
  push(tel, { speedUm, distanceUm, streamFps }) {
    const t = Number.isFinite(tel.t_capture) ? tel.t_capture : Date.now() / 1000;
    const row = { t, run: tel.run_id ?? null, distance: finite(distanceUm), speed: finite(speedUm),
      loopFps: finite(tel.fps), streamFps: finite(streamFps), stage: tel.stage_ms || {},
      currents: tel.currents ? [tel.currents.x, tel.currents.y, tel.currents.z].map(finite) : null };
    const prev = this.rows[this.rows.length - 1];
    if (prev && t <= prev.t) return; // a repeat
    this.firstLive ??= t; // the first sample this page received itself
    if (isGap(prev, row)) this.rows.push({ t: (prev.t + t) / 2, gap: true });
    this.rows.push(row);
    this.addStages(row.stage);
    this.trim(t - KEEP_S);
    this.dirty = true;
  }

  /** Stored rows of the current run, put before the first live sample (`um`: µm per px). */
  backfill(csvRows, um) {
    const firstLive = this.firstLive ?? Infinity;
    const older = csvRows.map((r) => rowFromCsv(r, um))
      .filter((r) => Number.isFinite(r.t) && r.t < firstLive && r.t >= firstLive - KEEP_S);
    if (!older.length) return 0;
    for (const r of older) this.addStages(r.stage);
    this.rows = withGaps([...older, ...this.rows.filter((r) => !r.gap)]);
    this.dirty = true;
    return older.length;
  }

  /** An event: a marker on every plot when it is one of MARKERS' kinds (once per id). */
  mark(ev) {
    const m = markerFor(ev);
    if (!m || (m.id != null && this.markers.some((x) => x.id === m.id))) return;
    this.markers.push(m);
    this.markers.sort((a, b) => a.t - b.t);
    this.dirty = true;
  }

  addStages(stage) {
    const fresh = Object.keys(stage).filter((k) => !this.stageKeys.includes(k));
    if (!fresh.length) return;
    this.stageKeys.push(...fresh);
    for (const k of fresh) if (MAIN_STAGES.includes(k) || this.stageKeys.length <= 4) this.shownStages.add(k);
    this.charts.stages.disconnect();
    this.charts.stages.destroy();
    this.charts.stages = makeChart(this.stageBox, "Loop stages [ms]", this.stageKeys,
      { shown: [...this.shownStages] });
    this.stagePicker();
    this.dirty = true;
  }

  /**
   * The stage legend shows the visible stages with their values; the others are one click
   * away in the "stages" chooser (a checkbox per stage), so 13 stages never crowd the plot.
   */
  stagePicker() {
    let pick = this.stageBox.querySelector(".stage-pick");
    if (!pick) {
      pick = document.createElement("details");
      pick.className = "stage-pick";
      pick.innerHTML = '<summary title="Choose the stages to plot">stages</summary><fieldset></fieldset>';
      this.stageBox.append(pick);
    }
    const boxes = this.stageKeys.map((k, i) => {
      const label = document.createElement("label");
      const input = Object.assign(document.createElement("input"), { type: "checkbox", checked: this.shownStages.has(k) });
      input.dataset.stage = k;
      input.addEventListener("change", () => {
        if (input.checked) this.shownStages.add(k);
        else this.shownStages.delete(k);
        this.charts.stages.setSeries(i + 1, { show: input.checked });
      });
      label.append(input, ` ${k}`);
      return label;
    });
    pick.querySelector("fieldset").replaceChildren(...boxes);
    pick.querySelector("fieldset").setAttribute("aria-label", "Loop stages to plot");
  }

  trim(cutoff) {
    let n = 0;
    while (n < this.rows.length && this.rows[n].t < cutoff) n++;
    if (n) this.rows.splice(0, n);
    while (this.markers.length && this.markers[0].t < cutoff) this.markers.shift();
  }

  /** Columns of the rows: [t, …]; a gap row is null in every series. */
  columns(pick) {
    return [this.rows.map((r) => r.t), ...pick.map((f) => this.rows.map((r) => (r.gap ? null : f(r) ?? null)))];
  }

  redraw() {
    if (!this.rows.length || document.hidden) return;
    const now = this.rows[this.rows.length - 1].t;
    const range = { min: now - this.windowS, max: now };
    const set = (chart, pick) => {
      chart.markers = this.markers;
      if (this.dirty) chart.setData(this.columns(pick), false);
      chart.setScale("x", range);
    };
    set(this.charts.distance, [(r) => r.distance]);
    set(this.charts.speed, [(r) => r.speed]);
    if (this.stageKeys.length) set(this.charts.stages, this.stageKeys.map((k) => (r) => finite(r.stage[k])));
    set(this.charts.fps, [(r) => r.loopFps, (r) => r.streamFps]);
    set(this.charts.currents, [0, 1, 2].map((i) => (r) => r.currents?.[i]));
    this.dirty = false;
  }
}
