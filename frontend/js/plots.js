// Live plots over the last N seconds: distance to target [µm], speed [µm/s], per-stage loop
// time [ms] and rates [fps].  Samples are buffered per telemetry message; charts redraw at 4 Hz.

import { makeChart } from "./charts.js";

const KEEP_S = 300;

export class LivePlots {
  constructor(grid, windowSelect) {
    this.grid = grid;
    this.windowS = Number(windowSelect.value);
    windowSelect.addEventListener("change", () => (this.windowS = Number(windowSelect.value)));
    this.t = [];
    this.cols = { distance: [], speed: [], loopFps: [], streamFps: [] };
    this.stageKeys = [];
    this.stages = {};
    this.charts = {};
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
  }

  /** One telemetry sample; `speedUm` [µm/s], `distanceUm` [µm], `streamFps` [Hz]. */
  push(tel, { speedUm, distanceUm, streamFps }) {
    const t = Number.isFinite(tel.t_capture) ? tel.t_capture : Date.now() / 1000;
    this.t.push(t);
    this.cols.distance.push(Number.isFinite(distanceUm) ? distanceUm : null);
    this.cols.speed.push(Number.isFinite(speedUm) ? speedUm : null);
    this.cols.loopFps.push(Number.isFinite(tel.fps) ? tel.fps : null);
    this.cols.streamFps.push(Number.isFinite(streamFps) ? streamFps : null);
    const stage = tel.stage_ms || {};
    for (const k of Object.keys(stage)) {
      if (!this.stages[k]) {
        this.stages[k] = new Array(this.t.length - 1).fill(null);
        this.stageKeys.push(k);
        this.rebuildStages();
      }
    }
    for (const k of this.stageKeys) this.stages[k].push(Number.isFinite(stage[k]) ? stage[k] : null);
    this.trim(t - KEEP_S);
  }

  trim(cutoff) {
    let n = 0;
    while (n < this.t.length && this.t[n] < cutoff) n++;
    if (!n) return;
    this.t.splice(0, n);
    for (const col of [...Object.values(this.cols), ...Object.values(this.stages)]) col.splice(0, n);
  }

  rebuildStages() {
    this.charts.stages.disconnect();
    this.charts.stages.destroy();
    this.charts.stages = makeChart(this.stageBox, "Loop stages [ms]", this.stageKeys);
  }

  redraw() {
    if (!this.t.length || document.hidden) return;
    const now = this.t[this.t.length - 1];
    const range = [now - this.windowS, now];
    const set = (chart, cols) => {
      chart.setData([this.t, ...cols], false);
      chart.setScale("x", { min: range[0], max: range[1] });
    };
    set(this.charts.distance, [this.cols.distance]);
    set(this.charts.speed, [this.cols.speed]);
    if (this.stageKeys.length) set(this.charts.stages, this.stageKeys.map((k) => this.stages[k]));
    set(this.charts.fps, [this.cols.loopFps, this.cols.streamFps]);
  }
}
