// Run panel (Start, Stop, E-STOP, parameters) and access (token, control lease).
// Parameter inputs show the values the server confirmed; an edited field is marked pending
// until the PUT answers, and reverts (with the server's reason) when rejected.

import { del, getToken, post, put, setToken } from "./api.js";
import { toast } from "./toast.js";

const $ = (id) => document.getElementById(id);
const PARAM_FIELDS = ["controller", "alpha", "robot_radius", "arrival_radius", "frequency",
  "amplitude", "loop_targets"];

export async function estop(store) {
  const btn = $("estop");
  btn.dataset.latched = "true";
  try {
    await post("/api/estop");
    toast("E-STOP: coils at zero", "info", 3000);
  } catch (err) {
    toast(`E-STOP failed: ${err.detail || err.message}`);
  }
  store.refresh?.();
}

async function action(store, path, what) {
  try {
    await post(path);
  } catch (err) {
    toast(`${what} rejected: ${err.detail || err.message}`);
  }
  store.refresh?.();
}

export function bindRunPanel(store) {
  $("estop").addEventListener("click", () => estop(store));
  $("run-start").addEventListener("click", () => action(store, "/api/runs", "Start"));
  $("run-stop").addEventListener("click", () => action(store, "/api/runs/current/stop", "Stop"));
  $("run-pause").addEventListener("click", () => {
    const paused = store.get().server?.state === "paused";
    action(store, `/api/runs/current/${paused ? "resume" : "pause"}`, paused ? "Resume" : "Pause");
  });
  $("estop-clear").addEventListener("click", () => action(store, "/api/estop/clear", "Clear E-stop"));
  for (const kind of ["targets", "waypoints"]) {
    $(`${kind}-clear`).addEventListener("click", async () => {
      try {
        const res = await del(`/api/${kind}`);
        store.set({ server: { ...store.get().server, [kind]: res[kind] } });
      } catch (err) {
        toast(`Clear rejected: ${err.detail || err.message}`);
      }
    });
  }
  const form = $("params-form");
  form.addEventListener("submit", (e) => e.preventDefault());
  for (const name of PARAM_FIELDS) {
    $(`p-${name}`).addEventListener("change", () => sendParam(store, name));
  }
}

function readField(name) {
  const el = $(`p-${name}`);
  if (el.type === "checkbox") return el.checked;
  if (el.tagName === "SELECT") return el.value;
  return el.value === "" ? null : Number(el.value);
}

async function sendParam(store, name) {
  const el = $(`p-${name}`);
  const value = readField(name);
  if (value === null || Number.isNaN(value)) return;
  el.dataset.pending = "true";
  try {
    const params = await put("/api/params", { [name]: value });
    const server = store.get().server || {};
    store.set({ server: { ...server, params: { ...(server.params || {}), ...params } } });
  } catch (err) {
    toast(`${el.labels?.[0]?.textContent || name} rejected: ${err.detail || err.message}`);
  }
  delete el.dataset.pending;
  renderParams(store.get(), true);
}

/** Show the server's parameters (skipping the field being edited unless `force`). */
export function renderParams(s, force = false) {
  const params = s.server?.params;
  if (!params) return;
  for (const name of PARAM_FIELDS) {
    const el = $(`p-${name}`);
    if (!force && (el.dataset.pending || document.activeElement === el)) continue;
    const v = params[name];
    if (v === undefined) continue;
    if (el.type === "checkbox") el.checked = Boolean(v);
    else el.value = typeof v === "number" ? String(+v.toFixed(3)) : v;
  }
}

export function renderRunPanel(s) {
  const server = s.server || {};
  const active = ["running", "paused", "stopping"].includes(server.state);
  $("run-start").disabled = !s.canControl || active || server.estop;
  $("run-stop").disabled = !s.canControl || !active;
  $("run-pause").disabled = !s.canControl || !["running", "paused"].includes(server.state);
  $("run-pause").textContent = server.state === "paused" ? "Resume" : "Pause";
  $("estop-clear").hidden = !server.estop;
  $("estop-clear").disabled = !s.canControl;
  $("estop").dataset.latched = server.estop ? "true" : "false";
  for (const el of document.querySelectorAll("#params-form input, #params-form select,"
    + " #targets-clear, #waypoints-clear, .toolbar .mode, #inflate-delta")) {
    if (el.classList.contains("mode")) continue; // modes stay usable for viewing hints
    el.disabled = !s.canControl;
  }
  renderParams(s);
}

export function bindAccess(store) {
  $("token-input").value = getToken();
  $("token-form").addEventListener("submit", (e) => {
    e.preventDefault();
    setToken($("token-input").value.trim());
    toast(getToken() ? "Token saved for this tab" : "Token cleared", "info", 2000);
    store.refresh?.();
  });
  $("lease-take").addEventListener("click", async () => {
    const s = store.get();
    const holder = s.lease?.holder;
    try {
      await post("/api/lease", { takeover: Boolean(holder && holder !== s.you) });
      toast("You have control", "info", 2000);
    } catch (err) {
      toast(`Take control failed: ${err.detail || err.message}`);
    }
    store.refresh?.();
  });
  $("lease-release").addEventListener("click", async () => {
    try {
      await del("/api/lease");
    } catch (err) {
      toast(`Release failed: ${err.detail || err.message}`);
    }
    store.refresh?.();
  });
}

export function renderAccess(s) {
  const holder = s.lease?.holder;
  const mine = Boolean(holder && holder === s.you);
  const needToken = Boolean(s.info?.token_required) && !getToken();
  const badge = $("access-mode");
  badge.textContent = s.canControl ? "in control" : needToken ? "read-only (token needed)" : "read-only";
  badge.dataset.level = s.canControl ? "ok" : "";
  $("token-form").hidden = !s.info?.token_required;
  $("lease-take").hidden = mine;
  $("lease-take").disabled = needToken;
  $("lease-take").textContent = holder && !mine ? `Take over from ${holder}` : "Take control";
  $("lease-release").hidden = !mine;
}
