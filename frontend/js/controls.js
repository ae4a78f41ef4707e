// @ts-check
// Run panel (Start, Pause, Stop, Clear E-stop), the E-STOP and access (token, control lease,
// takeover with a reason, the notice to an operator whose control was taken).
// Every control but the E-STOP is disabled while the link is down or the state is stale.

import { del, getToken, openapi, post, setToken } from "./api.js";
import { $, clock } from "./dom.js";
import { bindParams, renderParams } from "./params.js";
import { toast } from "./toast.js";

export async function estop(store) {
  $("estop").dataset.latched = "true";
  try {
    await post("/api/estop");
    toast("E-STOP: coils at zero", "info", 3000);
  } catch (err) {
    toast(`E-STOP failed: ${err.detail || err.message}. Use the rig's hardware stop.`);
  }
  store.refresh?.();
}

async function action(store, path, what, body = {}) {
  let ok = true;
  try {
    await post(path, body);
  } catch (err) {
    ok = false;
    toast(`${what} rejected: ${err.detail || err.message}`);
  }
  store.refresh?.();
  return ok;
}

/** Start, with the operator's note (kept in the field if the start is refused). */
async function start(store) {
  const note = $("run-note").value.trim();
  if (await action(store, "/api/runs", "Start", note ? { note } : {})) $("run-note").value = "";
}

export function bindRunPanel(store) {
  $("estop").addEventListener("click", () => estop(store));
  $("run-start").addEventListener("click", () => start(store));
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
  bindParams(store);
}

export function renderRunPanel(s) {
  const server = s.server || {};
  const active = ["running", "paused", "stopping"].includes(server.state);
  $("run-start").disabled = !s.canControl || active || server.estop;
  $("run-stop").disabled = !s.canControl || !active;
  $("run-pause").disabled = !s.canControl || !["running", "paused"].includes(server.state);
  $("run-pause").textContent = server.state === "paused" ? "Resume" : "Pause";
  $("estop-clear").disabled = !s.canControl;
  $("estop-clear").title = s.canControl ? "Clear the latched E-stop" : "Take control to clear the E-stop";
  $("estop").dataset.latched = server.estop ? "true" : "false";
  /** @type {NodeListOf<HTMLInputElement | HTMLSelectElement | HTMLButtonElement>} */
  const fields = document.querySelectorAll("#params-form input, #params-form select,"
    + " #targets-clear, #waypoints-clear, #inflate-delta, #run-note");
  for (const el of fields) {
    el.disabled = !s.canControl;
  }
  renderParams(s);
}

// -- access: token, lease, takeover ---------------------------------------------------------

let leaseTakesReason = false; // the server's LeaseIn schema has a `reason` field

async function takeControl(store, reason) {
  const s = store.get();
  const holder = s.lease?.holder;
  const body = { takeover: Boolean(holder && holder !== s.you) };
  if (body.takeover && reason && leaseTakesReason) body.reason = reason;
  try {
    await post("/api/lease", body);
    toast("You have control", "info", 2000);
  } catch (err) {
    toast(`Take control failed: ${err.detail || err.message}`);
  }
  store.refresh?.();
}

function bindTakeover(store) {
  const dialog = $("takeover-dialog");
  const reason = $("takeover-reason");
  openapi().then((doc) => {
    leaseTakesReason = Boolean(doc.components?.schemas?.LeaseIn?.properties?.reason);
  }).catch(() => {});
  $("lease-take").addEventListener("click", () => {
    const s = store.get();
    const holder = s.lease?.holder;
    if (!holder || holder === s.you) {
      takeControl(store);
      return;
    }
    $("takeover-holder").textContent = holder;
    $("takeover-since").textContent = s.lease?.since ? clock(s.lease.since * 1000) : "—";
    $("takeover-msg").hidden = true;
    reason.value = "";
    dialog.showModal();
    reason.focus();
  });
  $("takeover-form").addEventListener("submit", (e) => {
    e.preventDefault();
    if (/** @type {HTMLButtonElement | null} */ (e.submitter)?.value === "cancel") {
      dialog.close();
      return;
    }
    const why = reason.value.trim();
    if (!why) {
      $("takeover-msg").hidden = false;
      reason.focus();
      return;
    }
    dialog.close();
    takeControl(store, why);
  });
}

/**
 * While this tab holds the lease, renew it at a third of the server's TTL (`ttl_s` of
 * GET /api/lease; a server without a TTL gets no heartbeat).  Silent: no toast, no refresh.
 */
export function startHeartbeat(store) {
  let last = 0;
  setInterval(async () => {
    const s = store.get();
    const ttl = s.leaseTtl;
    const mine = s.lease?.holder && s.lease.holder === s.you;
    if (!mine || !s.linkUp || !Number.isFinite(ttl) || Date.now() - last < (ttl * 1000) / 3) return;
    last = Date.now();
    try {
      // renews only: never takes back a lease released meanwhile; the answer says who holds it
      const lease = await post("/api/lease", { renew: true });
      if (lease?.holder !== store.get().you) store.refresh?.();
    } catch {
      store.refresh?.(); // lost meanwhile: the lease op / state says so
    }
  }, 500);
}

/**
 * The operator in control lost it to someone else: a notice that stays until dismissed, with
 * who and why (`previous`/`reason` of the server's `op: lease`; the taker's own words, quoted).
 */
export function showDisplaced(by, reason, at = Date.now()) {
  $("lease-notice-who").textContent = by;
  $("lease-notice-when").textContent = clock(at);
  showDisplacedReason(reason);
  $("lease-notice").hidden = false;
}

/** The takeover's reason on the notice (it may arrive after the lease change, in its event). */
export function showDisplacedReason(reason) {
  const why = String(reason ?? "").trim().replace(/[.!?]+$/, "");
  $("lease-notice-reason").textContent = why ? `Reason: “${why}”.` : "No reason given.";
}

export function bindAccess(store) {
  $("token-input").value = getToken();
  $("token-form").addEventListener("submit", (e) => {
    e.preventDefault();
    setToken($("token-input").value.trim());
    store.set({ token: getToken() }); // the access panel depends on it (see its keys in main.js)
    toast(getToken() ? "Token saved for this tab" : "Token cleared", "info", 2000);
    store.refresh?.();
  });
  bindTakeover(store);
  $("lease-release").addEventListener("click", async () => {
    try {
      await del("/api/lease");
    } catch (err) {
      toast(`Release failed: ${err.detail || err.message}`);
    }
    store.refresh?.();
  });
  $("lease-notice-ok").addEventListener("click", () => ($("lease-notice").hidden = true));
}

export function renderAccess(s) {
  const holder = s.lease?.holder;
  const mine = Boolean(holder && holder === s.you);
  const needToken = Boolean(s.info?.token_required) && !getToken();
  const badge = $("access-mode");
  badge.textContent = !s.linkUp ? "offline" : s.canControl ? "in control"
    : needToken ? "read-only (token needed)" : "read-only";
  badge.dataset.level = s.canControl ? "ok" : "";
  $("estop-note").hidden = s.canControl;
  $("token-form").hidden = !s.info?.token_required;
  $("token-save").disabled = !s.linkUp;
  $("lease-take").hidden = mine;
  $("lease-take").disabled = needToken || !s.linkUp;
  $("lease-take").title = !s.linkUp ? "No link to the server"
    : needToken ? "Enter the control token first" : "";
  $("lease-take").textContent = holder && !mine ? "Take over…" : "Take control";
  if (holder && !mine && s.linkUp && !needToken) $("lease-take").title = `Take control from ${holder} (asks for a reason)`;
  $("lease-release").hidden = !mine;
  $("lease-release").disabled = !s.linkUp;
}
