// @ts-check
// The speed-model wizard (README "Speed model"; `parkour calibrate speed` on the served rig):
// with the robot selected, Start sweeps the frequency (POST /api/calibration/speed) while the
// server rolls the robot back and forth at each step and measures its speed from tracking;
// every step and the fit arrive as `op: speedCalibration`.  The plot shows the measured points,
// the fitted model (slope κ, step-out f_so) and the paper's Fig. 8D curve; Accept puts the fit
// to use (the navigator, the simulator, every later run's parameters), Discard forgets it, and
// "Rig's own" goes back to the rig's model.

import { del, get, post } from "./api.js";
import { makeChart } from "./charts.js";
import { $ } from "./dom.js";
import { toast } from "./toast.js";

/** Rolling speed [µm/s] of `model` ({kappa, step_out_hz, radius_um}) at `f` [Hz] (Adler). */
export function modelSpeed(model, f) {
  const fso = model.step_out_hz;
  const fEff = f <= fso ? f : f - Math.sqrt(f * f - fso * fso);
  return model.kappa * 2 * Math.PI * model.radius_um * fEff;
}

/** The sweep the form asks for: {frequencies_hz, amplitude_mt, frames}, or an Error. */
export function sweepBody(freqText, b0, frames) {
  const freqs = String(freqText).split(",").map((v) => v.trim()).filter(Boolean).map(Number);
  if (freqs.length < 3 || !freqs.every((f) => Number.isFinite(f) && f > 0)) {
    throw new Error("give 3 or more positive frequencies, separated by commas");
  }
  return { frequencies_hz: freqs, amplitude_mt: Number(b0), frames: Math.round(Number(frames)) };
}

/** uPlot columns: x = 0…f_max [Hz] (and every sample's f); measured, fit, Fig. 8D [µm/s]. */
export function speedColumns(doc) {
  const fMax = Math.max(100, ...doc.frequencies_hz, ...doc.samples.map((s) => s.frequency_hz));
  const xs = new Set(doc.samples.map((s) => s.frequency_hz));
  for (let f = 0; f <= fMax; f += 1) xs.add(f);
  const x = [...xs].sort((a, b) => a - b);
  const at = new Map(doc.samples.map((s) => [s.frequency_hz, s.speed_um_s]));
  const fit = doc.fit ? { ...doc.fit, radius_um: doc.radius_um } : doc.model;
  return [x, x.map((f) => at.get(f) ?? null), x.map((f) => (fit ? modelSpeed(fit, f) : null)),
    x.map((f) => modelSpeed(doc.reference, f))];
}

const PHASE_TEXT = { running: "sweeping", fitted: "fit ready", failed: "failed" };

export class SpeedWizard {
  constructor(store) {
    this.store = store;
    this.doc = null; // the last speedCalibration document
    this.chart = null;
    this.bind();
    this.refresh();
  }

  bind() {
    $("speed-panel").addEventListener("toggle", () => {
      if (/** @type {HTMLDetailsElement} */ ($("speed-panel")).open) this.refresh();
    });
    $("speed-start").addEventListener("click", () => this.call(() => post("/api/calibration/speed",
      sweepBody(this.value("speed-freqs"), this.value("speed-b0"), this.value("speed-frames")))));
    $("speed-cancel").addEventListener("click", () => this.call(() => del("/api/calibration/speed")));
    $("speed-accept").addEventListener("click", () => this.call(() => post("/api/calibration/speed/accept", {})));
    $("speed-discard").addEventListener("click", () => this.call(() => post("/api/calibration/speed/discard", {})));
    $("speed-reset").addEventListener("click", () => this.call(() => del("/api/calibration/speed/model")));
  }

  value(id) {
    return /** @type {HTMLInputElement} */ ($(id)).value;
  }

  async call(request) {
    try {
      this.show(await request());
    } catch (err) {
      toast(`Speed model: ${err.detail || err.message}`);
    }
  }

  async refresh() {
    try {
      this.show(await get("/api/calibration/speed"));
    } catch {
      /* the link: the next push or opening the panel again */
    }
  }

  /** A speedCalibration document (GET, a POST's answer or the WebSocket's push). */
  show(doc) {
    if (this.doc && doc.t < this.doc.t) return; // an older answer overtaken by a push
    this.doc = doc;
    const n = doc.samples.length;
    const last = doc.samples[n - 1];
    const fit = doc.fit;
    $("speed-panel").dataset.phase = doc.phase;
    $("speed-status").textContent = PHASE_TEXT[doc.phase]
      ?? (doc.model ? `κ ${doc.model.kappa.toFixed(4)}, f_so ${doc.model.step_out_hz.toFixed(1)} Hz` : "the rig's own");
    $("speed-progress").textContent = doc.phase === "running"
      ? `step ${n}/${doc.frequencies_hz.length}${last ? `: ${last.frequency_hz} Hz → ${last.speed_um_s.toFixed(1)} µm/s` : ""}`
      : doc.phase === "failed" ? `failed: ${doc.error}; coils at zero`
        : fit ? `fit: κ ${fit.kappa.toFixed(4)}, f_so ${fit.step_out_hz.toFixed(1)} Hz, top ${fit.top_speed_um_s.toFixed(0)} µm/s, RMS ${fit.rms_um_s.toFixed(1)} µm/s`
          : "";
    const m = doc.model;
    $("speed-model").textContent = m
      ? `in use: κ ${m.kappa.toFixed(4)}, f_so ${m.step_out_hz.toFixed(1)} Hz (R ${m.radius_um} µm), fitted ${new Date(m.fitted_at * 1000).toLocaleString()}`
      : "in use: the rig's own model";
    this.plot(doc);
    this.render(this.store.get());
  }

  plot(doc) {
    const box = $("speed-plot");
    box.dataset.points = String(doc.samples.length);
    box.dataset.fit = String(Boolean(doc.fit));
    if (!this.chart) {
      if (!(/** @type {HTMLDetailsElement} */ ($("speed-panel")).open)) return; // drawn when opened
      this.chart = makeChart(box, "Speed [µm/s] against f [Hz]", ["measured", "fit", "Fig. 8D"], {
        time: false,
        styles: [{ paths: () => null, points: { show: true, size: 7 } }, {}, { dash: [5, 4] }],
      });
    }
    this.chart.setData(/** @type {import("uplot").AlignedData} */ (speedColumns(doc)));
  }

  /** Start for the lease holder on an idle rig with the robot selected; the rest by phase. */
  render(s) {
    const server = s.server || {};
    const phase = this.doc?.phase ?? "idle";
    const ready = s.canControl && server.state === "idle" && !server.estop && server.robot != null;
    const set = (id, on) => { /** @type {HTMLButtonElement} */ ($(id)).disabled = !on; };
    set("speed-start", ready && phase !== "running");
    set("speed-cancel", phase === "running");
    set("speed-accept", s.canControl && phase === "fitted");
    set("speed-discard", s.canControl && (phase === "fitted" || phase === "failed"));
    set("speed-reset", s.canControl && Boolean(this.doc?.model) && phase !== "running");
    $("speed-hint").hidden = server.robot != null;
  }
}
