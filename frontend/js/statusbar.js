// @ts-check
// Status bar, COILS indicator, the latched E-stop banner, the link-lost banner and the "Now"
// panel.  Every status item carries the age of what it shows (data-age, drawn after the text)
// and turns grey with "?" once that is older than STALE_MS or the link is down: a dead link
// never looks alive.  Server-state items (camera, serial, run, lease, coils) are as fresh as
// the link when the state was received on the current connection: the server pushes a state
// message on every change and a pong every second.

import { $, ageText, clock, esc } from "./dom.js";
import { caseShort } from "./hud.js";

export const STALE_MS = 2000;

const fmt = (v, d = 1) => (Number.isFinite(v) ? v.toFixed(d) : "—");

/** When the data of `source` was last known current [epoch ms], or NaN if never. */
export function knownAt(s, source) {
  const seen = s.seen || {};
  const t = seen[source];
  if (!Number.isFinite(t)) return NaN;
  const pushed = source === "state" || source === "lease";
  return pushed && t >= s.openedAt ? Math.max(t, seen.msg || t) : t;
}

/** Age [ms] of `source` and whether it may be shown as current. */
export function freshness(s, source, now = Date.now()) {
  const at = knownAt(s, source);
  const age = now - at;
  const onThisLink = Number.isFinite(at) && (s.seen[source] >= s.openedAt);
  return { age, at, fresh: s.conn === "open" && onThisLink && age <= STALE_MS };
}

function stat(id, text, level, { age, at, fresh }, detail = text) {
  const el = $(id);
  const shown = fresh ? text : `${text.split(" ")[0]} ${Number.isFinite(at) ? "?" : "—"}`;
  if (el.textContent !== shown) el.textContent = shown;
  el.dataset.level = fresh ? level : "";
  el.dataset.stale = String(!fresh);
  el.dataset.age = Number.isFinite(age) ? (fresh ? ageText(age) : `${ageText(age)} ago`) : "";
  el.title = !Number.isFinite(at) ? `${detail}: not received yet`
    : fresh ? `${detail} (${ageText(age)} old)` : `last known: ${detail}, at ${clock(at)} (${ageText(age)} ago)`;
}

function connStat(s, now) {
  const el = $("st-conn");
  const msg = freshness(s, "msg", now);
  let text = "connecting…";
  let level = "warn";
  if (s.conn === "open") [text, level] = msg.fresh ? ["connected", "ok"] : ["link silent", "err"];
  else if (s.conn === "retry") [text, level] = [`disconnected · retry in ${Math.ceil(s.retryMs / 1000)} s`, "err"];
  if (el.textContent !== text) el.textContent = text;
  el.dataset.level = level;
  el.dataset.stale = String(!msg.fresh);
  el.dataset.age = Number.isFinite(msg.age) ? `${ageText(msg.age)}${msg.fresh ? "" : " ago"}` : "";
  el.title = Number.isFinite(msg.at) ? `last message from the server at ${clock(msg.at)}` : text;
}

export function renderStatus(s) {
  const now = Date.now();
  const server = s.server || {};
  connStat(s, now);
  const frame = freshness(s, "frame", now);
  stat("st-stream", `stream ${fmt(s.streamFps)} fps`, s.streamFps > 5 ? "ok" : "warn", frame);
  const lat = s.latencyMs;
  stat("st-latency", `latency ${fmt(lat, 0)} ms`, lat < 150 ? "ok" : "warn", frame);
  const stages = s.telemetry?.stage_ms || {};
  const total = stages.pipeline ?? Object.values(stages).reduce((a, b) => a + b, 0);
  const parts = Object.entries(stages).map(([k, v]) => `${k} ${fmt(v)}`).join(" · ");
  stat("st-loop", `loop ${fmt(total)} ms · ${fmt(s.telemetry?.fps)} Hz`, "ok",
    freshness(s, "telemetry", now), `loop ${parts} ms · ${fmt(s.telemetry?.fps)} Hz`);
  const state = freshness(s, "state", now);
  stat("st-camera", `camera ${server.camera_ok === false ? "FAULT" : "ok"}`,
    server.camera_ok === false ? "err" : "ok", state);
  stat("st-serial", `serial ${server.coils_ok === false ? "FAULT" : "ok"}`,
    server.coils_ok === false ? "err" : "ok", state);
  const run = server.estop ? "E-STOP latched" : `${server.state || "—"}${server.run_id ? ` #${server.run_id}` : ""}`;
  stat("st-run", `run ${run}`, server.estop || server.state === "error" ? "err"
    : server.state === "running" ? "ok" : "", state);
  const holder = s.lease?.holder;
  const mine = holder && holder === s.you;
  const who = holder ? (mine ? "you" : holder.split("@")[0]) : "free"; // the host is in the title
  stat("st-lease", `lease ${who}`, mine ? "ok" : holder ? "warn" : "", freshness(s, "lease", now),
    `lease ${holder ? `${holder}${mine ? " (you)" : ""}` : "free"}`);
  renderCoils(s, state);
  renderBanners(s, now);
}

/** COILS ON/OFF from `coils_active`; "COILS ?" when the state is not current. */
function renderCoils(s, state) {
  const el = $("coils");
  const on = s.server?.coils_active;
  const known = state.fresh && typeof on === "boolean";
  const text = !known ? "COILS ?" : on ? "COILS ON" : "COILS OFF";
  if (el.textContent !== text) el.textContent = text;
  el.dataset.state = !known ? "unknown" : on ? "on" : "off";
  el.title = known ? (on ? "The coils are being driven" : "The coils are at zero")
    : "Coil state unknown: no current state from the server";
}

function renderBanners(s, now) {
  const server = s.server || {};
  $("estop-banner").hidden = !server.estop;
  const down = !s.linkUp;
  const banner = $("link-banner");
  banner.hidden = !down;
  document.body.dataset.link = down ? "down" : "up";
  if (!down) return;
  const last = s.seen?.msg;
  $("link-last").textContent = Number.isFinite(last)
    ? `Last data at ${clock(last)} (${ageText(now - last)} ago); the picture is frozen there.`
    : "No data from the server yet.";
  $("link-retry").textContent = s.conn === "retry" ? `Reconnecting in ${Math.ceil(s.retryMs / 1000)} s…`
    : s.conn === "open" ? "Reconnected: waiting for the server's state…" : "Connecting…";
}

export function renderNow(s) {
  const t = s.telemetry || {};
  const um = s.info?.um_per_px ?? s.umPerPx ?? 1;
  const r = s.robot;
  const robot = r ? `${fmt(r[0], 0)}, ${fmt(r[1], 0)} px` : "—";
  const rows = [
    ["Robot", robot],
    ["Mode", t.mode ? `${t.mode}${caseShort(t.case) ? ` (${caseShort(t.case)})` : ""}` : "—"],
    ["Target", Number.isInteger(t.target_index) ? `#${t.target_index + 1}` : "—"],
    ["Distance", Number.isFinite(t.distance) ? `${fmt(t.distance * um, 0)} µm` : "—"],
    ["Speed", Number.isFinite(s.speedUm) ? `${fmt(s.speedUm, 0)} µm/s` : "—"],
    ["Obstacles", t.n_obstacles ?? "—"],
    ["Frame", t.seq ?? "—"],
  ];
  const dl = $("now-list");
  const html = rows.map(([k, v]) => `<dt>${esc(k)}</dt><dd>${esc(v)}</dd>`).join("");
  if (dl.innerHTML !== html) dl.innerHTML = html;
  dl.dataset.stale = String(!freshness(s, "telemetry").fresh);
}
