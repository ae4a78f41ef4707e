// @ts-check
// The field test (README "Manual drive"): one rotating field (α, β, f, B₀) or a per-axis uniform
// field held on an idle rig for a time limit (POST /api/field); the server's own timer zeroes
// the coils at the limit, and Zero now (DELETE /api/field) at once.  While a test holds the
// coils the panel shows what and how long, from GET /api/field.

import { del, get, post } from "./api.js";
import { $ } from "./dom.js";
import { toast } from "./toast.js";

const POLL_MS = 250; // while a test holds the coils

/** The form's numbers, or the first one that is not a number (named). */
function number(id, name) {
  const value = Number(/** @type {HTMLInputElement} */ ($(id)).value);
  if (!Number.isFinite(value)) throw new Error(`${name} must be a number`);
  return value;
}

export class FieldTest {
  constructor(store) {
    this.store = store;
    this.active = null; // the last GET /api/field answer while one holds the coils
    this.timer = null;
    this.bind();
  }

  bind() {
    $("field-form").addEventListener("submit", (e) => {
      e.preventDefault();
      this.apply(() => ({
        alpha_deg: number("field-alpha", "α"), beta_deg: number("field-beta", "β"),
        frequency_hz: number("field-f", "f"), amplitude_mt: number("field-b0", "B₀"),
      }));
    });
    for (const b of /** @type {NodeListOf<HTMLButtonElement>} */ (document.querySelectorAll(".field-axis"))) {
      b.addEventListener("click", () => this.apply(() => {
        const uniform = [0, 0, 0];
        uniform[Number(b.dataset.axis)] = number("field-axis-b", "axis B");
        return { uniform_mt: uniform };
      }));
    }
    $("field-zero").addEventListener("click", () => this.zero());
  }

  async apply(body) {
    try {
      this.show(await post("/api/field", { ...body(), seconds: number("field-seconds", "the time limit") }));
    } catch (err) {
      toast(`Field test refused: ${err.detail || err.message}`);
    }
  }

  async zero() {
    try {
      this.show(await del("/api/field"));
    } catch (err) {
      toast(`Zero refused: ${err.detail || err.message}`);
    }
  }

  show(field) {
    this.active = field.active ? field : null;
    const el = $("field-status");
    if (!field.active) el.textContent = "coils at zero";
    else {
      const what = field.uniform_mt ? `uniform (${field.uniform_mt.join(", ")}) mT`
        : `B₀ ${field.amplitude_mt} mT at ${field.frequency_hz} Hz, α ${Math.round(field.alpha_deg)}°`;
      el.textContent = `${what}: ${field.remaining_s.toFixed(1)} s left`;
    }
    $("field-form").dataset.active = String(Boolean(field.active));
    clearTimeout(this.timer);
    if (field.active) this.timer = setTimeout(() => this.poll(), POLL_MS);
    this.render(this.store.get());
  }

  async poll() {
    try {
      this.show(await get("/api/field"));
    } catch {
      this.timer = setTimeout(() => this.poll(), POLL_MS * 4); // the link: the status bar says so
    }
  }

  /** Apply for the lease holder on an idle rig without the E-stop; Zero whenever one holds. */
  render(s) {
    const server = s.server || {};
    const idle = server.state === "idle" && !server.estop;
    const form = /** @type {HTMLFormElement} */ ($("field-form"));
    for (const el of /** @type {NodeListOf<HTMLInputElement | HTMLButtonElement>} */ (form.querySelectorAll("input, button"))) {
      el.disabled = el.id === "field-zero" ? !this.active : !s.canControl || !idle;
    }
  }
}
