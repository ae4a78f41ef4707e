// Status bar and the "Now" panel: connection, stream fps, frame age, loop ms per stage,
// camera, serial link, run state and who holds the control lease.

const $ = (id) => document.getElementById(id);

function stat(id, text, level = "") {
  const el = $(id);
  if (el.textContent !== text) {
    el.textContent = text;
    el.title = text;
  }
  if ((el.dataset.level || "") !== level) el.dataset.level = level;
}

const fmt = (v, d = 1) => (Number.isFinite(v) ? v.toFixed(d) : "—");

export function renderStatus(s) {
  const server = s.server || {};
  const conn = s.conn === "open" ? ["connected", "ok"]
    : s.conn === "retry" ? [`reconnecting in ${Math.ceil(s.retryMs / 1000)} s`, "err"]
      : ["connecting…", "warn"];
  stat("st-conn", conn[0], conn[1]);
  stat("st-stream", `stream ${fmt(s.streamFps)} fps`, s.streamFps > 5 ? "ok" : "warn");
  const lat = s.latencyMs;
  stat("st-latency", `latency ${fmt(lat, 0)} ms`, !Number.isFinite(lat) ? "" : lat < 150 ? "ok" : "warn");
  const stages = s.telemetry?.stage_ms || {};
  const parts = Object.entries(stages).map(([k, v]) => `${k} ${fmt(v)}`);
  stat("st-loop", `loop ${parts.join(" · ") || "—"} ms · ${fmt(s.telemetry?.fps)} Hz`, parts.length ? "ok" : "");
  stat("st-camera", `camera ${server.camera_ok === false ? "FAULT" : "ok"}`,
    server.camera_ok === false ? "err" : "ok");
  stat("st-serial", `serial ${server.coils_ok === false ? "FAULT" : "ok"}`,
    server.coils_ok === false ? "err" : "ok");
  const run = server.estop ? "E-STOP latched" : `${server.state || "—"}${server.run_id ? ` #${server.run_id}` : ""}`;
  stat("st-run", `run ${run}`, server.estop || server.state === "error" ? "err"
    : server.state === "running" ? "ok" : "");
  const holder = s.lease?.holder;
  const mine = holder && holder === s.you;
  stat("st-lease", `lease ${holder ? (mine ? "you" : holder) : "free"}`, mine ? "ok" : holder ? "warn" : "");
}

export function renderNow(s) {
  const t = s.telemetry || {};
  const um = s.info?.um_per_px ?? s.umPerPx ?? 1;
  const r = s.robot;
  const robot = r ? `${fmt(r[0], 0)}, ${fmt(r[1], 0)} px` : "—";
  const rows = [
    ["Robot", robot],
    ["Mode", [t.mode, t.case].filter(Boolean).join(" / ") || "—"],
    ["Target", Number.isInteger(t.target_index) ? `#${t.target_index + 1}` : "—"],
    ["Distance", Number.isFinite(t.distance) ? `${fmt(t.distance * um, 0)} µm` : "—"],
    ["Speed", Number.isFinite(s.speedUm) ? `${fmt(s.speedUm, 0)} µm/s` : "—"],
    ["Obstacles", t.n_obstacles ?? "—"],
    ["Frame", t.seq ?? "—"],
  ];
  const dl = $("now-list");
  const html = rows.map(([k, v]) => `<dt>${k}</dt><dd>${v}</dd>`).join("");
  if (dl.innerHTML !== html) dl.innerHTML = html;
}
