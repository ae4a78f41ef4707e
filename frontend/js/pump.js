// @ts-check
// The syringe pump (README "Pump"; issue #20): the live page's Pump panel, shown when the rig
// has a pump (GET /api/pump).  It shows what the pump last reported — the rate [µL/min], the
// channel's mean flow speed ū = Q/A [µm/s], whether it pumps, and its link (answering, or the
// fault) — and sets a rate or stops it (PUT /api/pump), with the lease like every control.
// The server stops the pump on the E-stop; the panel reads the pump again on every pump event
// (stopped, fault, recovered), on every E-stop change and every few seconds while open, so it
// shows the pump stopped.

import { get, put } from "./api.js";
import { $ } from "./dom.js";

const POLL_MS = 3000; // while the panel is open

/** One line for a pump status (GET /api/pump). */
export function pumpLine(p) {
  if (!p?.present) return "no pump on this rig";
  const rate = `${p.running ? "pumping" : "stopped"} · ${Number(p.rate_ul_min).toFixed(2)} µL/min`;
  const mean = p.mean_speed_um_s === null || p.mean_speed_um_s === undefined
    ? "" : ` · ū ${Math.round(p.mean_speed_um_s)} µm/s`;
  const link = p.ok ? " · link ok" : ` · fault: ${p.fault}`;
  return rate + mean + link;
}

export class PumpPanel {
  /** @param {{ get(): any }} store */
  constructor(store) {
    this.store = store;
    this.pump = null; // the last GET/PUT /api/pump answer
    this.timer = null;
    this.busy = false;
    this.refusal = ""; // why the server refused the last rate, until the next one
    $("pump-set").addEventListener("click", () => {
      const rate = Number(/** @type {HTMLInputElement} */ ($("pump-rate")).value);
      if (Number.isFinite(rate)) this.set(rate);
      else {
        this.refusal = "The rate must be a number of µL/min.";
        this.render(this.store.get());
      }
    });
    $("pump-stop").addEventListener("click", () => this.set(0));
    const panel = /** @type {HTMLDetailsElement} */ ($("pump-panel"));
    panel.addEventListener("toggle", () => this.poll());
  }

  async refresh() {
    try {
      this.show(await get("/api/pump"));
    } catch {
      /* the link: the status bar says so */
    }
  }

  /** Read the pump now, and again every few seconds while the panel is open. */
  async poll() {
    clearTimeout(this.timer);
    await this.refresh();
    if (/** @type {HTMLDetailsElement} */ ($("pump-panel")).open) {
      this.timer = setTimeout(() => this.poll(), POLL_MS);
    }
  }

  async set(rate) {
    this.busy = true;
    this.render(this.store.get());
    try {
      this.refusal = "";
      this.show(await put("/api/pump", { rate_ul_min: rate }));
    } catch (err) {
      this.refusal = `Refused: ${err.detail || err.message}`;
      this.refresh();
    } finally {
      this.busy = false;
      this.render(this.store.get());
    }
  }

  show(p) {
    this.pump = p;
    const panel = $("pump-panel");
    panel.hidden = !p.present;
    panel.dataset.running = String(Boolean(p.running));
    panel.dataset.ok = String(Boolean(p.ok));
    $("pump-line").textContent = pumpLine(p);
    $("pump-status").textContent = !p.ok ? "fault" : p.running ? `${Number(p.rate_ul_min).toFixed(2)} µL/min` : "stopped";
    const rate = /** @type {HTMLInputElement} */ ($("pump-rate"));
    if (p.max_rate_ul_min) {
      rate.max = String(p.max_rate_ul_min);
      rate.min = String(-p.max_rate_ul_min);
    }
    this.render(this.store.get());
  }

  /** Set and Stop for the lease holder; a viewer, or anyone while the E-stop is latched (the
   * server has stopped the pump and refuses a rate), sees why not. */
  render(s) {
    const why = !s.canControl ? "Take control to set the pump."
      : s.server?.estop ? "E-stop is latched: the pump is stopped; clear it first." : "";
    for (const id of ["pump-set", "pump-stop", "pump-rate"]) {
      const el = /** @type {HTMLButtonElement | HTMLInputElement} */ ($(id));
      el.disabled = Boolean(why) || this.busy;
      el.title = why;
    }
    $("pump-why").textContent = why || this.refusal; // why it is disabled, else the last refusal
  }
}
