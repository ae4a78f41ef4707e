// @ts-check
// The Segmentation panel (README "Segmentation"): what the loop thresholds, tuned while looking
// at it.  Polarity, method, threshold, min area, grid g and the flat field go to PUT
// /api/segmentation as they move (the threshold slider while it is dragged: one request in
// flight, the newest value next); Auto (POST /api/segmentation/auto) picks them from the
// current frame; *Rig's own* puts the rig's back.  The view switch shows the raw frame, the mask the loop found (GET
// /api/segmentation/mask, pulled by this page alone, one at a time) or the mask over the frame.
// Controls follow the lease (a viewer sees them read-only, and may still switch the view); a
// field being edited (focused, typed in, or in flight) is never redrawn from the server, and a
// bad value stays in its field with the reason and its unit until fixed (Esc puts it back).

import { clientId, getToken, openapi, post, put, get } from "./api.js";
import { $ } from "./dom.js";
import { rangeText } from "./params.js";
import { toast } from "./toast.js";

const POLL_MS = 2000; // the settings and the frame's level while the panel is open
const MASK_GAP_MS = 80; // from one mask's arrival to the next request
const RETRY_MS = 1000; // after a failed mask request
const SAMPLE = 96; // the mask is sampled at SAMPLE × SAMPLE px for its foreground fraction
const CHOICES = ["polarity", "method"];
/** The number fields: label, unit, whole numbers only. */
const NUMBERS = {
  min_area: { label: "Min area", unit: "px²", integer: false },
  grid: { label: "Grid g", unit: "px", integer: true },
  flat_field: { label: "Flat field", unit: "px", integer: false },
};
const FIELDS = [...CHOICES, "threshold", ...Object.keys(NUMBERS)];
const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));
/** @param {string} name */
const el = (name) => /** @type {HTMLInputElement} */ ($(`seg-${name}`));

const TINT = "rgb(255, 80, 255)"; // the overlay's colour of the objects

/** The fraction of a mask image's RGBA pixels that are objects (white). */
export function foreground(data) {
  let on = 0;
  const n = data.length / 4;
  for (let i = 0; i < data.length; i += 4) if (data[i] > 127) on += 1;
  return n ? on / n : NaN;
}

export class SegmentationPanel {
  constructor(store, view) {
    this.store = store;
    this.view = view;
    this.seg = null; // the last GET/PUT answer
    this.bounds = {}; // name → JSON-schema bounds (SegmentationIn in /openapi.json)
    this.mode = "raw";
    this.maskSeq = -1;
    this.pulling = false;
    this.live = { inFlight: false, next: null }; // the threshold slider's requests
    this.sample = document.createElement("canvas");
    this.sample.width = this.sample.height = SAMPLE;
    this.bind();
    this.loadBounds();
    setInterval(() => this.open() && this.refresh(), POLL_MS);
  }

  open() {
    return /** @type {HTMLDetailsElement} */ ($("seg-panel")).open;
  }

  async refresh() {
    try {
      this.show(await get("/api/segmentation"));
    } catch {
      /* the link is down (the status bar says so), or the pipeline has none: retried */
    }
  }

  async loadBounds() {
    try {
      const props = (await openapi()).components.schemas.SegmentationIn.properties;
      for (const name of Object.keys(NUMBERS)) {
        const spec = props[name]?.anyOf?.find((s) => s.type === "number" || s.type === "integer") || {};
        const b = {};
        for (const k of ["minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum"]) {
          if (Number.isFinite(spec[k])) b[k] = spec[k];
        }
        this.bounds[name] = b;
        el(name).min = String(b.minimum ?? "");
        el(name).max = String(b.maximum ?? "");
      }
    } catch {
      /* the inputs' own min stays; the server still checks */
    }
  }

  bind() {
    $("seg-panel").addEventListener("toggle", () => this.open() && this.refresh());
    $("seg-form").addEventListener("submit", (e) => e.preventDefault());
    $("seg-view").addEventListener("change", () => this.setMode(/** @type {HTMLSelectElement} */ ($("seg-view")).value));
    for (const name of CHOICES) el(name).addEventListener("change", () => this.send(name));
    const slider = el("threshold");
    slider.addEventListener("input", () => {
      $("seg-threshold-value").textContent = slider.value;
      this.sendLive(Number(slider.value));
    });
    for (const name of Object.keys(NUMBERS)) {
      const input = el(name);
      input.addEventListener("input", () => {
        input.dataset.dirty = "true";
        if (!$(`seg-${name}-msg`).hidden) this.showProblem(name, this.problem(name));
      });
      input.addEventListener("change", () => this.send(name));
      input.addEventListener("keydown", (e) => {
        if (e.key === "Escape" && input.dataset.dirty) this.revert(name);
      });
    }
    $("seg-auto").addEventListener("click", () => this.auto());
    $("seg-rig").addEventListener("click", () => this.seg && this.apply(this.seg.rig, "Rig's own"));
    $("seg-badge").addEventListener("click", () => this.setMode("raw"));
  }

  // -- sending ---------------------------------------------------------------------------

  /** The plain-words problem with a number field's text, or "" when it may be sent. */
  problem(name) {
    const input = el(name);
    const { label, unit, integer } = NUMBERS[name];
    const range = rangeText(this.bounds[name] || {}, unit);
    const raw = input.value;
    const what = integer ? "a whole number" : "a number";
    if (input.validity.badInput || raw === "" || !Number.isFinite(Number(raw))) {
      return `${label} needs ${what}${range ? ` ${range}` : ""}.`;
    }
    const v = Number(raw);
    const b = this.bounds[name] || {};
    const bad = (integer && !Number.isInteger(v)) || (b.minimum !== undefined && v < b.minimum)
      || (b.maximum !== undefined && v > b.maximum);
    return bad ? `${label} must be ${what}${range ? ` ${range}` : ""}; you entered ${raw} ${unit}.` : "";
  }

  showProblem(name, text) {
    const msg = $(`seg-${name}-msg`);
    msg.textContent = text;
    msg.hidden = !text;
    if (text) el(name).setAttribute("aria-invalid", "true");
    else el(name).removeAttribute("aria-invalid");
  }

  /** A 422 item for this field in the same words (its bound and unit), else the reason. */
  serverProblem(name, err) {
    const items = Array.isArray(err.body?.detail) ? err.body.detail : [];
    const item = items.find((d) => (d.loc || []).at(-1) === name);
    if (!item) return `Not applied: ${err.detail || err.message}.`;
    const c = item.ctx || {};
    const range = rangeText({ minimum: c.ge, exclusiveMinimum: c.gt, maximum: c.le, exclusiveMaximum: c.lt },
      NUMBERS[name]?.unit ?? "");
    return range ? `${NUMBERS[name]?.label ?? name} must be ${range}.` : `Not applied: ${item.msg}.`;
  }

  value(name) {
    return CHOICES.includes(name) ? el(name).value : Number(el(name).value);
  }

  async send(name) {
    const input = el(name);
    if (NUMBERS[name]) {
      const text = this.problem(name);
      this.showProblem(name, text);
      if (text) return; // kept in the field, marked, until it is fixed
    }
    const sent = input.value;
    input.dataset.pending = "true";
    try {
      const seg = await put("/api/segmentation", { [name]: this.value(name) });
      if (input.value === sent) delete input.dataset.dirty; // nothing typed while in flight
      delete input.dataset.pending;
      if (NUMBERS[name]) this.showProblem(name, "");
      this.show(seg);
    } catch (err) {
      delete input.dataset.pending;
      if (NUMBERS[name]) this.showProblem(name, this.serverProblem(name, err));
      else toast(`Segmentation not changed: ${err.detail || err.message}`);
    }
  }

  /** The threshold while the slider moves: one PUT in flight, then the newest value.  Moving
   * it while a per-frame method (Otsu, triangle, adaptive) is on picks the fixed level: the
   * slider starts from the level that method found on the last frame. */
  async sendLive(threshold) {
    const live = this.live;
    live.next = threshold;
    if (live.inFlight) return;
    live.inFlight = true;
    const slider = el("threshold");
    slider.dataset.pending = "true";
    while (live.next !== null) {
      const value = live.next;
      live.next = null;
      try {
        const method = this.seg?.settings.method;
        const fix = method && method !== "fixed" && this.seg?.settings.polarity !== "hsv";
        this.seg = await put("/api/segmentation", fix ? { threshold: value, method: "fixed" } : { threshold: value });
      } catch (err) {
        toast(`Threshold not changed: ${err.detail || err.message}`);
        live.next = null;
      }
    }
    live.inFlight = false;
    delete slider.dataset.pending;
    if (this.seg) this.show(this.seg);
  }

  /** Every setting at once (Auto's answer, the rig's own). */
  async apply(settings, what) {
    try {
      this.show(await put("/api/segmentation", settings), true);
      $("seg-auto-result").textContent = `${what}: ${settings.polarity}, ${settings.method}`;
    } catch (err) {
      toast(`${what} not applied: ${err.detail || err.message}`);
    }
  }

  async auto() {
    const button = /** @type {HTMLButtonElement} */ ($("seg-auto"));
    button.disabled = true;
    $("seg-auto-result").textContent = "looking…";
    try {
      const r = await post("/api/segmentation/auto");
      const c = r.chosen;
      this.show(r.segmentation, true);
      $("seg-auto-result").textContent = `${c.polarity}, ${c.method} ${c.level}: ${c.objects} objects`;
      $("seg-auto-result").title = `count stability ${c.stability} (${c.counts.join("/")} at level −8/0/+8), `
        + `contrast η ${c.contrast}, min area ${c.min_area} px²`;
    } catch (err) {
      $("seg-auto-result").textContent = "";
      toast(`Auto segmentation failed: ${err.detail || err.message}`);
    }
    this.render(this.store.get());
  }

  revert(name) {
    const input = el(name);
    delete input.dataset.dirty;
    this.showProblem(name, "");
    if (this.seg) input.value = String(this.seg.settings[name]);
  }

  // -- showing ---------------------------------------------------------------------------

  /** The server's settings in the fields, except one being edited (unless `all`: Auto). */
  show(seg, all = false) {
    this.seg = seg;
    const s = seg.settings;
    for (const name of FIELDS) {
      const input = el(name);
      if (all) {
        delete input.dataset.dirty;
        if (NUMBERS[name]) this.showProblem(name, "");
      }
      const editing = document.activeElement === input || input.dataset.dirty || input.dataset.pending;
      if (editing && !all) continue;
      input.value = String(name === "threshold" ? this.level(seg) : s[name]);
    }
    const slider = el("threshold");
    if (all || !(document.activeElement === slider || slider.dataset.pending)) {
      $("seg-threshold-value").textContent = s.method === "fixed" ? String(s.threshold)
        : `${this.level(seg)} ${s.method === "adaptive" ? "(local)" : "(auto)"}`;
    }
    const panel = $("seg-panel");
    panel.dataset.polarity = s.polarity;
    panel.dataset.method = s.method;
    $("seg-status").textContent = `${s.polarity} · ${s.method}`;
    this.render(this.store.get());
    if (this.mode === "raw") this.counts(seg.objects, seg.level, NaN, seg.seq);
  }

  /** Where the slider stands: the fixed level, or the level the frame's method found. */
  level(seg) {
    const s = seg.settings;
    return s.method === "fixed" || seg.level == null ? s.threshold : seg.level;
  }

  /** Controls for the lease holder only; the view switch for everyone. */
  render(s) {
    const off = !s.canControl || !this.seg;
    for (const name of FIELDS) el(name).disabled = off;
    /** @type {HTMLButtonElement} */ ($("seg-auto")).disabled = off;
    /** @type {HTMLButtonElement} */ ($("seg-rig")).disabled = off;
    const fixed = this.seg?.settings.method === "fixed";
    $("seg-threshold").title = fixed ? "The fixed method's gray level"
      : "The level the method found on the last frame; moving it switches to that fixed level";
  }

  /** The live telemetry's obstacle count while the view is raw (the mask gives its own). */
  renderTelemetry(s) {
    if (!this.open() || this.mode !== "raw" || !s.telemetry) return;
    this.counts(s.telemetry.n_obstacles, this.seg?.level ?? null, NaN, s.telemetry.seq);
  }

  counts(objects, level, fraction, seq) {
    const p = $("seg-counts");
    const parts = [`${objects ?? "—"} objects`, `level ${level ?? "—"}`];
    if (Number.isFinite(fraction)) parts.push(`foreground ${(fraction * 100).toFixed(1)}%`);
    const text = parts.join(" · ");
    if (p.textContent !== text) p.textContent = text;
    p.dataset.objects = String(objects ?? "");
    p.dataset.level = String(level ?? "");
    p.dataset.foreground = Number.isFinite(fraction) ? fraction.toFixed(4) : "";
    p.dataset.seq = String(seq ?? "");
  }

  // -- the view --------------------------------------------------------------------------

  setMode(mode) {
    this.mode = mode;
    /** @type {HTMLSelectElement} */ ($("seg-view")).value = mode;
    const badge = $("seg-badge"); // seen with the panel shut: the view is not the raw frame
    badge.hidden = mode === "raw";
    badge.textContent = `${mode === "mask" ? "Mask" : "Overlay"} view ✕`;
    this.view.setMask(null, mode);
    $("seg-view-info").textContent = mode === "raw" ? "" : "…";
    if (mode !== "raw") this.pull();
  }

  /** Pull masks one at a time while the view wants them (this page only). */
  async pull() {
    if (this.pulling) return;
    this.pulling = true;
    while (this.mode !== "raw") {
      if (document.hidden || $("view-live").hidden) {
        await sleep(RETRY_MS);
        continue;
      }
      const mode = this.mode;
      try {
        const headers = { "X-Client-Id": clientId() };
        const token = getToken();
        if (token) headers.Authorization = `Bearer ${token}`;
        // the one-bit mask for both views: the overlay's tint is drawn here, not encoded there
        const res = await fetch(`/api/segmentation/mask?view=mask&after=${this.maskSeq}`, { headers });
        if (!res.ok) throw new Error(`HTTP ${res.status}`);
        const bitmap = await createImageBitmap(await res.blob());
        const seq = Number(res.headers.get("X-Frame-Seq"));
        const level = res.headers.get("X-Threshold-Level");
        if (this.mode !== mode) {
          bitmap.close();
          continue;
        }
        this.maskSeq = seq;
        const fraction = this.measure(bitmap);
        this.view.setMask(mode === "overlay" ? tinted(bitmap) : bitmap, mode);
        this.counts(Number(res.headers.get("X-Objects")), level === "none" ? null : Number(level),
          fraction, seq);
        $("seg-view-info").textContent = `#${seq}`;
        await sleep(MASK_GAP_MS);
      } catch {
        $("seg-view-info").textContent = "no mask";
        await sleep(RETRY_MS);
      }
    }
    this.pulling = false;
  }

  measure(bitmap) {
    const ctx = this.sample.getContext("2d", { willReadFrequently: true });
    ctx.clearRect(0, 0, SAMPLE, SAMPLE);
    ctx.imageSmoothingEnabled = false; // nearest pixels: a mask stays binary
    ctx.drawImage(bitmap, 0, 0, SAMPLE, SAMPLE);
    return foreground(ctx.getImageData(0, 0, SAMPLE, SAMPLE).data);
  }
}

/** The mask in the tint's colour on black (the view screens it over the frame: black adds
 * nothing, so only the objects are tinted); the bitmap is closed. */
function tinted(bitmap) {
  const canvas = document.createElement("canvas");
  canvas.width = bitmap.width;
  canvas.height = bitmap.height;
  const ctx = canvas.getContext("2d");
  ctx.drawImage(bitmap, 0, 0);
  ctx.globalCompositeOperation = "multiply";
  ctx.fillStyle = TINT;
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  bitmap.close();
  return canvas;
}
