// @ts-check
// Start a protocol from the dashboard (README "Protocols"; issue #20): the live page's
// "Start a protocol" panel.  Paste a protocol file (TOML or JSON) or pick one of the bundled
// examples (GET /api/protocols/examples: a list of trials, the speed characterisation of
// Fig. 8D, the flow characterisation of Fig. 8G); Start sends the text to the server
// (POST /api/protocols/text), which checks it against the rig and starts it, and the Protocol
// panel then follows it.  What the server refuses is listed under the text, one reason a line
// in plain words.  Starting needs control (the lease), like every control; a viewer sees the
// button disabled and why.

import { get, post } from "./api.js";
import { $ } from "./dom.js";

/** One error's place in words: ["body", "text", "trials", 0, "repeats"] → "trials #1 › repeats". */
export function place(loc) {
  return (loc || [])
    .filter((p) => p !== "body" && p !== "text")
    .map((p) => (typeof p === "number" ? `#${p + 1}` : String(p).replaceAll("_", " ")))
    .join(" › ");
}

/** The server's refusal as plain lines: each pydantic issue "where: what", or the reason(s). */
export function reasons(err) {
  const detail = err?.body?.detail;
  if (Array.isArray(detail)) {
    return detail.map((d) => {
      const where = place(d.loc);
      return where ? `${where}: ${d.msg}` : d.msg;
    });
  }
  const text = typeof detail === "string" ? detail : err?.detail || err?.message || String(err);
  return text.split("; ").filter(Boolean);
}

/** "json" when the text is a JSON object, else "toml". */
export const formatOf = (text) => (text.trimStart().startsWith("{") ? "json" : "toml");

export class ProtocolStarter {
  /** @param {{ get(): any }} store @param {(progress: any) => void} started */
  constructor(store, started) {
    this.store = store;
    this.started = started;
    this.examples = null; // loaded when the panel first opens
    this.busy = false;
    const panel = /** @type {HTMLDetailsElement} */ ($("proto-load-panel"));
    panel.addEventListener("toggle", () => panel.open && this.loadExamples());
    $("proto-example").addEventListener("change", () => this.pick());
    $("proto-start").addEventListener("click", () => this.start());
    $("proto-text").addEventListener("input", () => this.showErrors([]));
  }

  async loadExamples() {
    if (this.examples) return;
    try {
      this.examples = await get("/api/protocols/examples");
    } catch {
      return; // the link: the status bar says so; opening the panel again retries
    }
    const select = /** @type {HTMLSelectElement} */ ($("proto-example"));
    for (const [i, e] of this.examples.entries()) {
      const option = document.createElement("option");
      option.value = String(i);
      option.textContent = `${e.name} (${e.file})`;
      select.append(option);
    }
  }

  pick() {
    const i = /** @type {HTMLSelectElement} */ ($("proto-example")).value;
    const example = i === "" ? null : this.examples?.[Number(i)];
    if (!example) return;
    /** @type {HTMLTextAreaElement} */ ($("proto-text")).value = example.text;
    this.showErrors([]);
  }

  async start() {
    const text = /** @type {HTMLTextAreaElement} */ ($("proto-text")).value;
    if (!text.trim()) {
      this.showErrors(["Paste a protocol, or pick an example, first."]);
      return;
    }
    this.busy = true;
    this.render(this.store.get());
    try {
      const progress = await post("/api/protocols/text", { text, format: formatOf(text) });
      this.showErrors([]);
      $("proto-load-status").textContent = `protocol ${progress.id} started`;
      this.started(progress);
    } catch (err) {
      this.showErrors(reasons(err));
    } finally {
      this.busy = false;
      this.render(this.store.get());
    }
  }

  showErrors(lines) {
    const list = $("proto-errors");
    list.replaceChildren(...lines.map((line) => {
      const li = document.createElement("li");
      li.textContent = line;
      return li;
    }));
    list.hidden = lines.length === 0;
  }

  /** Start for the lease holder only; a viewer sees why not. */
  render(s) {
    const button = /** @type {HTMLButtonElement} */ ($("proto-start"));
    const why = s.canControl ? "" : "Take control to start a protocol.";
    button.disabled = !s.canControl || this.busy;
    button.title = why;
    $("proto-start-why").textContent = why;
  }
}
