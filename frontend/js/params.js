// @ts-check
// Loop parameter fields.  A field shows the value the server confirmed unless the operator is
// editing it: a focused, dirty (typed since the last confirmation) or pending (PUT in flight)
// field is never redrawn from the server.  Values are checked against the server's own bounds
// (ParamsIn in /openapi.json) before they are sent; a bad value stays in the field with a plain
// message beside it until it is fixed, and a server rejection is shown there too.  Esc in a
// field puts the confirmed value back.

import { openapi, put } from "./api.js";
import { $ } from "./dom.js";

/** Field name → the label and unit used in messages. */
export const FIELDS = {
  controller: { label: "Controller", unit: "" },
  alpha: { label: "α", unit: "" },
  robot_radius: { label: "R", unit: "px" },
  arrival_radius: { label: "γ", unit: "px" },
  frequency: { label: "f", unit: "Hz" },
  amplitude: { label: "B₀", unit: "mT" },
  loop_targets: { label: "Loop targets", unit: "" },
};
const NAMES = Object.keys(FIELDS);
const NUMERIC = ["alpha", "robot_radius", "arrival_radius", "frequency", "amplitude"];
const bounds = {}; // name → {minimum, exclusiveMinimum, maximum, exclusiveMaximum}

/**
 * The field of parameter `name`: an <input> (number or checkbox) or a <select>, which is read
 * and written only through what it shares with an input (`type`, `value`, `validity`, `dataset`).
 * @param {string} name
 */
const el = (name) => /** @type {HTMLInputElement} */ ($(`p-${name}`));
const withUnit = (v, unit) => (unit ? `${v} ${unit}` : `${v}`);

/** "between 1 and 50", "more than 0 px and at most 500 px" from JSON-schema bounds. */
export function rangeText(b, unit) {
  if (b.minimum !== undefined && b.maximum !== undefined) {
    return `between ${b.minimum} and ${withUnit(b.maximum, unit)}`;
  }
  const parts = [];
  if (b.minimum !== undefined) parts.push(`at least ${withUnit(b.minimum, unit)}`);
  if (b.exclusiveMinimum !== undefined) parts.push(`more than ${withUnit(b.exclusiveMinimum, unit)}`);
  if (b.maximum !== undefined) parts.push(`at most ${withUnit(b.maximum, unit)}`);
  if (b.exclusiveMaximum !== undefined) parts.push(`less than ${withUnit(b.exclusiveMaximum, unit)}`);
  return parts.join(" and ");
}

/** The plain-words problem with a typed value, or "" when it may be sent. */
export function problem(name, raw, badInput = false) {
  const { label, unit } = FIELDS[name];
  const b = bounds[name] || {};
  const range = rangeText(b, unit);
  if (badInput || (raw !== "" && !Number.isFinite(Number(raw)))) {
    return `${label} must be a number${range ? ` ${range}` : ""}.`;
  }
  if (raw === "") return `${label} is needed: enter a number${range ? ` ${range}` : ""}.`;
  const v = Number(raw);
  const bad = (b.minimum !== undefined && v < b.minimum)
    || (b.exclusiveMinimum !== undefined && v <= b.exclusiveMinimum)
    || (b.maximum !== undefined && v > b.maximum)
    || (b.exclusiveMaximum !== undefined && v >= b.exclusiveMaximum);
  return bad ? `${label} must be ${range}; you entered ${withUnit(raw, unit)}.` : "";
}

/** A server 422 item ({loc, msg, ctx}) for this field in the same plain words. */
function serverProblem(name, err) {
  const items = Array.isArray(err.body?.detail) ? err.body.detail : [];
  const item = items.find((d) => (d.loc || []).at(-1) === name);
  if (!item) return `Not applied: ${err.detail || err.message}.`;
  const c = item.ctx || {};
  const b = { minimum: c.ge, exclusiveMinimum: c.gt, maximum: c.le, exclusiveMaximum: c.lt };
  const range = rangeText(b, FIELDS[name].unit);
  return range ? `${FIELDS[name].label} must be ${range}.` : `Not applied: ${item.msg}.`;
}

function showProblem(name, text) {
  const input = el(name);
  const msg = $(`p-${name}-msg`);
  msg.textContent = text;
  msg.hidden = !text;
  if (text) input.setAttribute("aria-invalid", "true");
  else input.removeAttribute("aria-invalid");
}

/** Bounds from the server's schema (else the inputs' min/max stay as written in the page). */
export async function loadBounds() {
  let schema;
  try {
    schema = (await openapi()).components.schemas.ParamsIn.properties;
  } catch {
    return;
  }
  for (const name of NUMERIC) {
    const spec = schema[name]?.anyOf?.find((s) => s.type === "number") || schema[name] || {};
    const b = {};
    for (const k of ["minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum"]) {
      if (Number.isFinite(spec[k])) b[k] = spec[k];
    }
    bounds[name] = b;
    const input = el(name);
    input.min = b.minimum ?? b.exclusiveMinimum ?? "";
    input.max = b.maximum ?? b.exclusiveMaximum ?? "";
  }
}

function readField(name) {
  const input = el(name);
  if (input.type === "checkbox") return input.checked;
  if (input.tagName === "SELECT") return input.value;
  return Number(input.value);
}

function showValue(name, v) {
  const input = el(name);
  if (input.type === "checkbox") input.checked = Boolean(v);
  else input.value = typeof v === "number" ? String(+v.toFixed(3)) : v;
}

async function send(store, name) {
  const input = el(name);
  if (NUMERIC.includes(name)) {
    const text = problem(name, input.value, input.validity.badInput);
    showProblem(name, text);
    if (text) return; // kept in the field, marked, until the operator fixes it
  }
  const value = readField(name);
  const sentText = input.type === "checkbox" ? String(input.checked) : input.value;
  input.dataset.pending = "true";
  try {
    const params = await put("/api/params", { [name]: value });
    const server = store.get().server || {};
    store.set({ server: { ...server, params: { ...(server.params || {}), ...params } } });
    const now = input.type === "checkbox" ? String(input.checked) : input.value;
    if (now === sentText) { // nothing typed while it was in flight: show the confirmed value
      delete input.dataset.dirty;
      if (document.activeElement !== input) showValue(name, params[name]);
    }
    showProblem(name, "");
  } catch (err) {
    showProblem(name, serverProblem(name, err));
  }
  delete input.dataset.pending;
}

function revert(store, name) {
  const v = store.get().server?.params?.[name];
  delete el(name).dataset.dirty;
  showProblem(name, "");
  if (v !== undefined) showValue(name, v);
}

export function bindParams(store) {
  $("params-form").addEventListener("submit", (e) => e.preventDefault());
  for (const name of NAMES) {
    const input = el(name);
    input.addEventListener("input", () => {
      input.dataset.dirty = "true";
      const shown = !$(`p-${name}-msg`).hidden;
      if (shown && NUMERIC.includes(name)) {
        showProblem(name, problem(name, input.value, input.validity.badInput));
      }
    });
    input.addEventListener("change", () => send(store, name));
    input.addEventListener("keydown", (e) => {
      if (e.key === "Escape" && input.dataset.dirty) revert(store, name);
    });
  }
  loadBounds();
}

/** Show the server's parameters, never in a field the operator is editing. */
export function renderParams(s) {
  const params = s.server?.params;
  if (!params) return;
  for (const name of NAMES) {
    const input = el(name);
    const editing = document.activeElement === input || input.dataset.dirty || input.dataset.pending;
    if (editing || params[name] === undefined) continue;
    showValue(name, params[name]);
  }
}
