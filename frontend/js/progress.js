// @ts-check
// Run progress, pure: which targets and waypoints a run has reached (from the navigator's
// events and the telemetry's target_index), how far is left (straight legs: robot → the
// waypoints left → the current target → the targets after it, a lower bound), an ETA from a
// smoothed speed, and the plain words for a run's outcome.  No DOM: node --test runs it.

/** The number in "target 2 reached" / "waypoint 1 reached" (1-based), else null. */
export function reachedNumber(kind, message) {
  const what = { target_reached: "target", waypoint_reached: "waypoint" }[kind];
  if (!what) return null;
  const m = new RegExp(`${what} (\\d+) reached`).exec(message || "");
  return m ? Number(m[1]) : null;
}

/** A fresh progress record for run `runId` started at `startedAt` [epoch s]. */
export function newProgress(runId, startedAt = null) {
  return { runId, startedAt, endedAt: null, targets: 0, waypoints: 0, speed: NaN,
    speedT: null, outcome: null };
}

/** Fold one event into `p` (a new object when something changed, else `p` itself). */
export function foldEvent(p, ev, nTargets) {
  if (!p || (ev.run_id != null && ev.run_id !== p.runId)) return p;
  const n = reachedNumber(ev.kind, ev.message);
  if (ev.kind === "target_reached" && n !== null && n > p.targets) return { ...p, targets: n };
  if (ev.kind === "waypoint_reached" && n !== null && n > p.waypoints) return { ...p, waypoints: n };
  if (ev.kind === "targets_complete" && p.targets < nTargets) return { ...p, targets: nTargets };
  return p;
}

/** Fold one telemetry message: target_index k means targets 1..k are reached; speed EMA. */
export function foldTelemetry(p, tel, speedUm, tau = 3) {
  if (!p || tel.run_id !== p.runId) return p;
  const out = { ...p };
  if (Number.isInteger(tel.target_index) && tel.target_index > out.targets) out.targets = tel.target_index;
  const t = tel.t_capture;
  if (Number.isFinite(speedUm) && Number.isFinite(t)) {
    const dt = out.speedT === null ? Infinity : Math.max(0, t - out.speedT);
    const w = Number.isFinite(out.speed) ? 1 - Math.exp(-dt / tau) : 1;
    out.speed = Number.isFinite(out.speed) ? out.speed + w * (speedUm - out.speed) : speedUm;
    out.speedT = t;
  }
  return out;
}

const dist = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1]);

/** Straight-line path left [px]: robot → waypoints left → target k → later targets. */
export function remainingPx(robot, targets, waypoints, p) {
  const k = Math.min(p.targets, targets.length);
  if (k >= targets.length) return 0;
  const path = [...waypoints.slice(p.waypoints), ...targets.slice(k)]; // waypoints come first
  if (!robot) return NaN;
  let total = 0;
  let at = robot;
  for (const q of path) {
    total += dist(at, q);
    at = q;
  }
  return total;
}

/** Seconds to go at `speed` [µm/s] for `remainingUm` [µm]; null when not moving. */
export function etaSeconds(remainingUm, speed, minSpeed = 1) {
  if (!Number.isFinite(remainingUm) || !Number.isFinite(speed) || speed < minSpeed) return null;
  return remainingUm / speed;
}

/** 75 → "1:15", 3725 → "1:02:05"; non-finite → "—". */
export function duration(s) {
  if (!Number.isFinite(s) || s < 0) return "—";
  const whole = Math.round(s);
  const [h, m, sec] = [Math.floor(whole / 3600), Math.floor((whole % 3600) / 60), whole % 60];
  const pad = (v) => String(v).padStart(2, "0");
  return h ? `${h}:${pad(m)}:${pad(sec)}` : `${m}:${pad(sec)}`;
}

const STATUS_WORD = { success: "Success", abort: "Aborted", fail: "Failed" };

/** The outcome line of a run record: "Run 7 failed: robot lost for 25 frames (12.0 s)". */
export function outcomeText(run) {
  const word = STATUS_WORD[run.status] || run.status;
  const took = Number.isFinite(run.ended_at - run.started_at)
    ? ` after ${duration(run.ended_at - run.started_at)}` : "";
  return `Run ${run.id}: ${word}${run.reason ? ` (${run.reason})` : ""}${took}`;
}

/** The "target k of n" words while a run is active (k is the target being driven to). */
export function targetWords(p, n, active) {
  if (!n) return "no targets";
  const reached = Math.min(p?.targets ?? 0, n);
  if (!active || reached >= n) return `${reached} of ${n} targets reached`;
  return `target ${reached + 1} of ${n}`;
}
