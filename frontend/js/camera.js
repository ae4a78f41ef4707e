// @ts-check
// The camera panel (README "Camera"): exposure, gain and frame rate sliders for the settings
// the camera has (GET /api/camera; the others are shown as not supported), the camera's own
// auto-exposure where it has one, a one-shot Auto (POST /api/camera/auto), and a live
// histogram of the streamed frame with its mean gray level and clipped fraction.  A slider is
// sent when let go (PUT /api/camera) and never redrawn while it is being moved.

import { get, post, put } from "./api.js";
import { $ } from "./dom.js";
import { toast } from "./toast.js";

const HISTOGRAM_MS = 500; // the histogram's refresh while the panel is open
const POLL_MS = 5000; // the settings' refresh while open (another operator may change them)
const SAMPLE = 160; // the frame is sampled at SAMPLE × SAMPLE px for the histogram
const BINS = 64;
const CLIPPED = 250; // as the server counts it (backend/service/camera_control.py)
// Slider ↔ value: exposure on a log scale (its range spans decades), the others linear.
const SCALES = {
  exposure_ms: { toSlider: Math.log10, fromSlider: (v) => 10 ** v, step: 0.01, digits: 2 },
  gain_db: { toSlider: (v) => v, fromSlider: (v) => v, step: 0.5, digits: 1 },
  fps: { toSlider: (v) => v, fromSlider: (v) => v, step: 1, digits: 0 },
};

/** Mean gray level (0–255), clipped fraction and a BINS-bin histogram of RGBA pixel data. */
export function levels(data) {
  const bins = new Array(BINS).fill(0);
  let sum = 0;
  let clipped = 0;
  const n = data.length / 4;
  for (let i = 0; i < data.length; i += 4) {
    const y = 0.299 * data[i] + 0.587 * data[i + 1] + 0.114 * data[i + 2];
    sum += y;
    if (y >= CLIPPED) clipped += 1;
    bins[Math.min(BINS - 1, Math.floor((y * BINS) / 256))] += 1;
  }
  return { mean: n ? sum / n : NaN, clipped: n ? clipped / n : NaN, bins };
}

export class CameraPanel {
  constructor(store, view) {
    this.store = store;
    this.view = view;
    this.camera = null; // the last GET /api/camera answer
    this.sample = document.createElement("canvas");
    this.sample.width = this.sample.height = SAMPLE;
    this.bind();
    setInterval(() => this.open() && this.drawHistogram(), HISTOGRAM_MS);
    setInterval(() => this.open() && this.refresh(), POLL_MS);
  }

  open() {
    return $("camera-panel").open;
  }

  async refresh() {
    try {
      this.show(await get("/api/camera"));
    } catch {
      /* the link is down: the status bar says so; retried at the next poll */
    }
  }

  bind() {
    $("camera-panel").addEventListener("toggle", () => this.open() && this.refresh());
    for (const name of Object.keys(SCALES)) {
      const input = /** @type {HTMLInputElement} */ ($(`cam-${name}`));
      input.addEventListener("input", () => this.showValue(name, SCALES[name].fromSlider(Number(input.value))));
      input.addEventListener("change", () => this.send({ [name]: this.rounded(name, input.value) }));
    }
    $("cam-auto_exposure").addEventListener("change", () => {
      this.send({ auto_exposure: $("cam-auto_exposure").checked });
    });
    $("cam-auto").addEventListener("click", () => this.auto());
  }

  rounded(name, sliderValue) {
    const scale = SCALES[name];
    return Number(scale.fromSlider(Number(sliderValue)).toFixed(scale.digits + 1));
  }

  async send(change) {
    try {
      this.show(await put("/api/camera", change));
    } catch (err) {
      toast(`Camera setting refused: ${err.detail || err.message}`);
      this.refresh(); // back to what the camera has
    }
  }

  async auto() {
    const button = $("cam-auto");
    button.disabled = true;
    $("cam-auto-result").textContent = "adjusting…";
    try {
      const r = await post("/api/camera/auto");
      this.show(r.camera);
      $("cam-auto-result").textContent = r.converged
        ? `mean ${r.mean.toFixed(0)} at ${r.exposure_ms.toFixed(2)} ms`
        : `stopped at the ${r.stopped_by}: mean ${r.mean.toFixed(0)} (target ${r.target})`;
    } catch (err) {
      $("cam-auto-result").textContent = "";
      toast(`Auto exposure failed: ${err.detail || err.message}`);
    }
    this.render(this.store.get());
  }

  /** Sliders and their values from a GET/PUT answer (the one being moved is left alone). */
  show(camera) {
    this.camera = camera;
    $("camera-panel").dataset.camera = camera.camera;
    for (const name of Object.keys(SCALES)) {
      const input = /** @type {HTMLInputElement} */ ($(`cam-${name}`));
      const limit = camera.limits[name];
      const row = /** @type {HTMLElement} */ (input.closest(".cam-row"));
      row.dataset.supported = String(Boolean(limit));
      input.title = limit ? "" : `not supported by this camera (${camera.camera})`;
      if (!limit) {
        $(`cam-${name}-value`).textContent = `not supported by ${camera.camera}`;
        continue;
      }
      const scale = SCALES[name];
      input.min = String(scale.toSlider(limit.minimum));
      input.max = String(scale.toSlider(limit.maximum));
      input.step = String(scale.step);
      const value = camera.settings[name];
      if (document.activeElement !== input && value != null) input.value = String(scale.toSlider(value));
      if (document.activeElement !== input) this.showValue(name, value);
    }
    const auto = $("cam-auto_exposure");
    const autoRow = /** @type {HTMLElement} */ (auto.closest(".cam-row"));
    autoRow.dataset.supported = String(Boolean(camera.limits.auto_exposure));
    auto.checked = Boolean(camera.settings.auto_exposure);
    $("cam-auto_exposure-value").textContent = camera.limits.auto_exposure ? ""
      : `not supported by ${camera.camera}`;
    this.render(this.store.get());
  }

  /** A supported setting's value in its unit, as the server names it (GET /api/camera). */
  showValue(name, value) {
    const unit = this.camera?.limits[name]?.unit ?? "";
    $(`cam-${name}-value`).textContent = value == null ? "—" : `${Number(value).toFixed(SCALES[name].digits)} ${unit}`;
  }

  /** Controls enabled for the lease holder, and only for the settings the camera has. */
  render(s) {
    const limits = this.camera?.limits || {};
    for (const name of [...Object.keys(SCALES), "auto_exposure"]) {
      /** @type {HTMLInputElement} */ ($(`cam-${name}`)).disabled = !s.canControl || !limits[name];
    }
    $("cam-auto").disabled = !s.canControl || !limits.exposure_ms;
    const st = this.camera?.settings;
    $("camera-status").textContent = !st ? "" : st.exposure_ms != null
      ? `${st.exposure_ms.toFixed(2)} ms${st.gain_db != null ? ` · ${st.gain_db.toFixed(1)} dB` : ""}`
      : this.camera.camera;
  }

  /** The histogram of the frame on the live view, sampled small (the stream's raw frame). */
  drawHistogram() {
    const bitmap = this.view.bitmap;
    if (!bitmap) return;
    const ctx = this.sample.getContext("2d", { willReadFrequently: true });
    ctx.drawImage(bitmap, 0, 0, SAMPLE, SAMPLE);
    const { mean, clipped, bins } = levels(ctx.getImageData(0, 0, SAMPLE, SAMPLE).data);
    const canvas = $("cam-histogram");
    canvas.dataset.mean = mean.toFixed(1);
    canvas.dataset.clipped = clipped.toFixed(4);
    const g = canvas.getContext("2d");
    const { width, height } = canvas;
    g.clearRect(0, 0, width, height);
    const top = Math.max(...bins, 1);
    g.fillStyle = getComputedStyle(canvas).color;
    const w = width / BINS;
    bins.forEach((count, i) => {
      const h = (count / top) * (height - 2);
      g.fillRect(i * w, height - h, Math.max(1, w - 1), h);
    });
    g.fillStyle = "#f85149";
    g.fillRect((mean / 256) * width - 1, 0, 2, height);
    $("cam-levels").textContent = `mean ${mean.toFixed(0)} · clipped ${(clipped * 100).toFixed(1)}%`;
  }
}
