// @ts-check
// Dashboard entry: wires the live stream, the view, modes, panels and the two routes.

import { get, getText, getToken } from "./api.js";
import { CameraPanel } from "./camera.js";
import { Recorder } from "./clips.js";
import {
  bindAccess, bindRunPanel, estop, renderAccess, renderRunPanel, showDisplaced, showDisplacedReason,
  startHeartbeat,
} from "./controls.js";
import { parseCsv } from "./csv.js";
import { $, ageText, clock, esc } from "./dom.js";
import { EventLog } from "./eventlog.js";
import { FieldTest } from "./field.js";
import { SpeedWizard } from "./speed.js";
import { Hud, renderClickNotes } from "./hud.js";
import { estopKey, isTextEntry } from "./keys.js";
import { ManualDrive } from "./manual.js";
import { MODES, Modes } from "./modes.js";
import { drawOverlay, robotOf } from "./overlay.js";
import { noteForEvent, noteForLinkLost, noteForRun, Notifier } from "./notify.js";
import { LivePlots } from "./plots.js";
import { ProtocolPanel, ProtocolsPage } from "./protocols.js";
import { ProtocolStarter } from "./protocol_start.js";
import { PumpPanel } from "./pump.js";
import { RunsPage } from "./runs.js";
import { ScaleTool } from "./scale.js";
import { SegmentationPanel } from "./segmentation.js";
import { reachedShown, renderProgress, RunTracker } from "./runstatus.js";
import { freshness, renderNow, renderStatus } from "./statusbar.js";
import { createStore } from "./store.js";
import { LiveView } from "./view.js";
import { connectLive } from "./ws.js";

const store = createStore({
  mode: "robot", pending: [], conn: "connecting", retryMs: 0, server: null, telemetry: null,
  info: null, lease: null, you: null, canControl: false, streamFps: NaN, latencyMs: NaN,
  speedUm: NaN, robot: null, inflatePreview: null, progress: null, manualRun: null,
  // liveness: when each kind of data last arrived [epoch ms], and when the link last opened
  seen: {}, openedAt: Infinity, linkUp: false, now: Date.now(), token: getToken(),
});
const seen = (source) => (store.get().seen[source] = Date.now());

const hud = new Hud($("hud"), $("hud-toggle"));
const view = new LiveView($("live-canvas"), {
  onClick: (x, y) => modes.click(x, y),
  onWheel: (e) => {
    const s = store.get();
    if (s.mode !== "inflate" || !s.inflatePreview || e.ctrlKey) return false;
    modes.setDelta(s.inflatePreview.delta - Math.sign(e.deltaY) * (e.shiftKey ? 10 : 2));
    $("inflate-delta").value = store.get().inflatePreview.delta;
    return true;
  },
  drawOverlay: (ctx, t) => drawOverlay(ctx, t, { ...store.get(), reached: reachedShown(store.get()) }),
  onViewChange: (t) => {
    $("zoom-label").textContent = `${Math.round(t.zoom * 100)}%`;
    hud.setScale(t.scale);
    renderClickNotes($("click-notes"), store.get().pending, t);
  },
});
const modes = new Modes(store, view);
const log = new EventLog($("event-log"));
const plots = new LivePlots($("live-plots"), $("plot-window"));
const runs = new RunsPage(store);
const protocol = new ProtocolPanel(store);
const protocols = new ProtocolsPage();
const starter = new ProtocolStarter(store, (p) => protocol.onProgress(p));
const pump = new PumpPanel(store);
const manual = new ManualDrive(store);
const camera = new CameraPanel(store, view);
const field = new FieldTest(store);
const speed = new SpeedWizard(store);
const recorder = new Recorder(view);
const scale = new ScaleTool(store, view);
const segmentation = new SegmentationPanel(store, view);
const notifier = new Notifier($("notify-toggle"));
const tracker = new RunTracker(store, {
  onJoin: (runId, joined) => joined && backfillPlots(runId),
  onOutcome: (run) => notifier.show(noteForRun(run)),
});

/** A viewer who joins mid-run: the run's stored telemetry and events onto the live plots. */
async function backfillPlots(runId) {
  try {
    const [csv, events] = await Promise.all([getText(`/api/runs/${runId}/telemetry.csv`),
      get(`/api/runs/${runId}/events?limit=2000`)]);
    const s = store.get();
    plots.backfill(parseCsv(csv), s.info?.um_per_px ?? s.umPerPx ?? 1);
    for (const ev of events) plots.mark(ev);
  } catch {
    /* the live samples still arrive */
  }
}

// -- server state --------------------------------------------------------------------------

/** Link up = open and the server's state received on this connection, and still current. */
function linkUp(s) {
  return s.conn === "open" && freshness(s, "state").fresh;
}

function controlAllowed(s) {
  const holder = s.lease?.holder;
  return s.linkUp && Boolean(holder && holder === s.you)
    && (!s.info?.token_required || Boolean(getToken()));
}

function setState(patch) {
  const wasUp = store.get().linkUp;
  store.set(patch);
  const up = linkUp(store.get());
  store.set({ linkUp: up });
  store.set({ canControl: controlAllowed(store.get()) });
  if (wasUp && !up) {
    const last = store.get().seen.msg;
    notifier.show(noteForLinkLost(Number.isFinite(last)
      ? `Last data at ${clock(last)} (${ageText(Date.now() - last)} ago).` : ""));
  }
  if (patch.server) tracker.onState(store.get().server);
}

/** A lease change; the operator who held it and lost it to someone else is told who. */
function setLease(lease, reason) {
  const s = store.get();
  const was = s.lease?.holder;
  if (was && was === s.you && lease.holder && lease.holder !== s.you) {
    showDisplaced(lease.holder, reason ?? lease.reason);
  }
  seen("lease");
  const same = s.lease && s.lease.holder === lease.holder && s.lease.since === lease.since;
  if (!same) setState({ lease: { holder: lease.holder, since: lease.since } }); // same: no redraw
}

store.refresh = async () => {
  try {
    const [st, leaseInfo] = await Promise.all([get("/api/state"), get("/api/lease").catch(() => ({}))]);
    const { lease, you, rig, um_per_px: umPerPx, ...server } = st;
    if (store.get().conn !== "open") return; // an answer from before the link dropped
    seen("state");
    store.set({ you, leaseTtl: leaseInfo.ttl_s ?? null });
    setLease(lease);
    setState({ server: { ...store.get().server, ...server }, umPerPx });
    if (server.frame_size) view.setFrameSize(...server.frame_size);
    if (!store.get().robot && server.robot) store.set({ robot: server.robot });
  } catch {
    /* the WebSocket status shows the outage */
  }
};

// -- live stream ---------------------------------------------------------------------------

const frameTimes = [];
let decoding = false;
let nextBlob = null;

async function decode(blob) {
  decoding = true;
  try {
    view.setBitmap(await createImageBitmap(blob));
  } catch {
    /* a corrupt JPEG: skip it */
  }
  decoding = false;
  if (nextBlob) {
    const b = nextBlob;
    nextBlob = null;
    decode(b);
  }
}

function onFrame(frame) {
  seen("msg");
  seen("frame");
  const now = performance.now();
  frameTimes.push(now);
  while (frameTimes.length && frameTimes[0] < now - 2000) frameTimes.shift();
  const span = now - frameTimes[0]; // [ms]; under 0.5 s of frames the rate is noise
  const fps = span >= 500 ? ((frameTimes.length - 1) * 1000) / span : NaN;
  store.set({ streamFps: fps, latencyMs: (Date.now() / 1000 - frame.tCapture) * 1000, lastSeq: frame.seq });
  if (decoding) nextBlob = frame.jpeg;
  else decode(frame.jpeg);
}

let lastRobot = null;
function onTelemetry(tel) {
  seen("telemetry");
  const s = store.get();
  const um = s.info?.um_per_px ?? s.umPerPx ?? 1;
  const r = robotOf(tel);
  let speedUm = Number.isFinite(tel.speed_um_s) ? tel.speed_um_s : NaN;
  if (!Number.isFinite(speedUm) && r && lastRobot && tel.t_capture > lastRobot.t) {
    speedUm = (Math.hypot(r[0] - lastRobot.x, r[1] - lastRobot.y) * um) / (tel.t_capture - lastRobot.t);
  }
  lastRobot = r ? { x: r[0], y: r[1], t: tel.t_capture } : null;
  const distanceUm = Number.isFinite(tel.distance) ? tel.distance * um : NaN;
  plots.push(tel, { speedUm, distanceUm, streamFps: s.streamFps });
  // no position while nothing is selected (a click the tracker refused leaves none)
  const fallback = tel.robot_state === "unselected" ? null : s.server?.robot ?? null;
  store.set({ telemetry: tel, speedUm, robot: r ?? fallback });
  if (tel.selection) modes.selectionOutcome(tel.selection);
  tracker.onTelemetry(tel, speedUm);
  view.dirty = true;
}

function onJson(msg) {
  seen("msg");
  if (msg.op === "serverInfo") {
    setState({ info: msg });
    const f = store.get().server?.frame_size || [msg.frame.width, msg.frame.height];
    view.setFrameSize(...f);
  } else if (msg.op === "state") {
    const { op, t, ...server } = msg;
    seen("state");
    setState({ server: { ...store.get().server, ...server } });
    if (server.frame_size) view.setFrameSize(...server.frame_size);
    view.dirty = true;
  } else if (msg.op === "telemetry") {
    onTelemetry(msg);
  } else if (msg.op === "protocol") {
    protocol.onProgress(msg.progress);
  } else if (msg.op === "lease") {
    setLease(msg); // pushed on connect and on every change
  } else if (msg.op === "speedCalibration") {
    speed.show(msg); // the speed-model wizard's steps and fit
  } else if (msg.op === "event") {
    log.add([msg]);
    plots.mark(msg);
    tracker.onEvent(msg);
    notifier.show(noteForEvent(msg));
    if (msg.kind.startsWith("pump_") || msg.kind.startsWith("estop") || msg.data?.action === "pump") {
      pump.refresh(); // the pump stopped (E-stop), failed, recovered, or another client set it
    }
    const why = msg.data?.reason; // the takeover event's data: {previous, reason}
    if (msg.kind === "lease_takeover" && why && !$("lease-notice").hidden) showDisplacedReason(why);
  }
}

async function loadEvents() {
  try {
    const events = await get(`/api/events?limit=300&after_id=${log.lastId}`);
    log.add(events);
    for (const ev of events) plots.mark(ev);
  } catch {
    /* retried on the next connect */
  }
}

const link = connectLive({
  onOpen: () => {
    tracker.relink();
    setState({ conn: "open", openedAt: Date.now() });
    store.refresh();
    loadEvents();
    protocol.load();
    pump.refresh();
  },
  onClose: (delay) => setState({ conn: "retry", retryMs: delay }),
  onJson,
  onFrame,
});
// Ages move on without messages: re-derive liveness (and what it enables) 4× a second.
setInterval(() => setState({ now: Date.now() }), 250);
// Fallback only: lease and state changes are pushed over /ws; this catches anything missed.
setInterval(() => store.get().conn === "open" && store.refresh(), 15000);

// -- rendering -----------------------------------------------------------------------------

// Each panel redraws only when its slice of the state changed (store.renders counts them):
// a telemetry message redraws "Now", the progress strip and the overlay, not the controls.
const LIVENESS = ["now", "conn", "retryMs", "openedAt", "linkUp"];
store.subscribe(renderStatus, { name: "status", keys: [...LIVENESS, "server", "info", "lease", "you"] });
store.subscribe(renderAccess, { name: "access", keys: ["linkUp", "canControl", "lease", "you", "info", "token"] });
store.subscribe(renderRunPanel, { name: "runPanel", keys: ["server", "canControl"] });
store.subscribe((s) => manual.render(s), { name: "manual", keys: ["server", "canControl", "manualRun"] });
store.subscribe((s) => camera.render(s), { name: "camera", keys: ["canControl"] });
store.subscribe((s) => field.render(s), { name: "field", keys: ["server", "canControl"] });
store.subscribe((s) => speed.render(s), { name: "speed", keys: ["server", "canControl"] });
store.subscribe((s) => protocol.render(s), { name: "protocol", keys: ["canControl"] });
store.subscribe((s) => starter.render(s), { name: "protocolStart", keys: ["canControl"] });
store.subscribe((s) => pump.render(s), { name: "pump", keys: ["server", "canControl"] });
store.subscribe((s) => scale.render(s), { name: "scale", keys: ["canControl"] });
store.subscribe((s) => segmentation.render(s), { name: "segmentation", keys: ["canControl"] });
store.subscribe((s) => segmentation.renderTelemetry(s), { name: "segCounts", keys: ["telemetry"] });
store.subscribe(renderNow, { name: "now", keys: ["now", "telemetry", "robot", "speedUm", "info", "umPerPx"] });
store.subscribe(renderPoints, { name: "points", keys: ["server", "pending", "progress"] });
store.subscribe(renderProgress, { name: "progress", keys: ["now", "server", "progress", "robot", "info"] });
store.subscribe(() => (view.dirty = true), { name: "overlay", keys: ["progress"] });
store.subscribe((s) => hud.render(s), {
  name: "hud", keys: ["telemetry", "streamFps", "robot", "speedUm", "server", "info", "umPerPx"],
});
store.subscribe((s) => renderClickNotes($("click-notes"), s.pending, view.t), {
  name: "clickNotes", keys: ["pending"],
});
store.subscribe((s) => {
  for (const b of /** @type {NodeListOf<HTMLElement>} */ (document.querySelectorAll(".toolbar .mode"))) {
    b.setAttribute("aria-pressed", String(b.dataset.mode === s.mode));
  }
  $("inflate-ctl").hidden = !(s.mode === "inflate" && s.inflatePreview);
  if (s.inflatePreview) $("inflate-value").textContent = `${s.inflatePreview.delta} px (#${s.inflatePreview.id})`;
}, { name: "toolbar", keys: ["mode", "inflatePreview"] });

function renderPoints(s) {
  const reached = reachedShown(s);
  const fill = (id, pts, pending, prefix, done) => {
    const at = (x, y) => esc(`${Math.round(x)}, ${Math.round(y)}`);
    const items = (pts || []).map(([x, y], i) => (i < done
      ? `<li data-reached="true">${prefix}${i + 1}: ${at(x, y)} <span class="reached">✓ reached</span></li>`
      : `<li>${prefix}${i + 1}: ${at(x, y)}</li>`));
    for (const p of pending) items.push(`<li data-pending="true">${at(p.x, p.y)} (pending)</li>`);
    const html = items.join("");
    if ($(id).innerHTML !== html) $(id).innerHTML = html;
  };
  fill("target-list", s.server?.targets, s.pending.filter((p) => p.kind === "target"), "T", reached.targets);
  fill("waypoint-list", s.server?.waypoints, s.pending.filter((p) => p.kind === "waypoint"), "W",
    reached.waypoints);
}

// -- input ---------------------------------------------------------------------------------

for (const b of /** @type {NodeListOf<HTMLElement>} */ (document.querySelectorAll(".toolbar .mode"))) {
  b.addEventListener("click", () => modes.set(b.dataset.mode));
}
$("zoom-fit").addEventListener("click", () => view.fit());
$("inflate-delta").addEventListener("input", () => modes.setDelta(Number($("inflate-delta").value)));

// Capture phase: the E-STOP shortcut works whatever has focus (README "Operator keys").
document.addEventListener("keydown", (e) => {
  if (!estopKey(e)) return;
  e.preventDefault();
  e.stopPropagation();
  estop(store);
}, true);

document.addEventListener("keydown", (e) => {
  const target = /** @type {Element} */ (e.target);
  if (isTextEntry(target) || target.closest?.("dialog") || e.ctrlKey || e.metaKey || e.altKey) return;
  if (manual.handlesKey(e)) return; // WASD and the arrows drive during a manual run
  const key = e.key.toLowerCase();
  if (MODES[key] && !$("view-live").hidden) {
    modes.set(MODES[key]);
  } else if (key === "0") view.fit();
  else if (key === "+" || key === "=") view.zoomBy(1.25);
  else if (key === "-") view.zoomBy(0.8);
  else if (key === "h") hud.toggle();
});

bindRunPanel(store);
bindAccess(store);
startHeartbeat(store);
modes.set("robot");

// -- routes --------------------------------------------------------------------------------

function route() {
  const [, page = "live", id] = location.hash.split("/");
  const onRuns = page === "runs";
  const onProtocols = page === "protocols";
  $("view-live").hidden = onRuns || onProtocols;
  $("view-runs").hidden = !onRuns;
  $("view-protocols").hidden = !onProtocols;
  $("nav-live").toggleAttribute("aria-current", !onRuns && !onProtocols);
  $("nav-runs").toggleAttribute("aria-current", onRuns || onProtocols);
  if (onProtocols) {
    runs.hide();
    $("nav-runs").setAttribute("aria-current", "page"); // the protocols page is part of the runs
    protocols.show(id ? Number(id) : null);
  } else if (onRuns) {
    $("nav-runs").setAttribute("aria-current", "page");
    runs.show(id ? Number(id) : null);
  } else {
    runs.hide();
    $("nav-live").setAttribute("aria-current", "page");
    view.resize();
  }
}
window.addEventListener("hashchange", route);
route();

window.parkour = {
  store, view, link, plots, tracker, notifier, manual, camera, field, recorder, scale, segmentation, hud,
  speed, protocol, starter, pump,
}; // for the console, debugging and the browser tests
