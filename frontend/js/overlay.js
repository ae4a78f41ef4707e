// @ts-check
// Client-side markers drawn over the frame (screen space, so they stay crisp at any zoom):
// robot, numbered targets with their arrival circle γ, waypoints, obstacle safety zones with
// inflation δ, and pending clicks (dashed) until the server confirms or rejects them.  Reached
// targets and waypoints are filled with a check mark (`s.reached`), the current target is bold.
// The stream carries the raw frame, so the scene's layers are drawn here too, each on a dark
// casing (≥ 3:1 against the light scene and the dark cells alike) and told apart by shape, not
// colour alone: safety zones thin dashed rings, the planned path a solid line with dots at its
// vertices, the zone that triggered an escape a thick dashed ring with its case in words, a
// rejected click a ✕ (its reason is a note beside it, hud.js); while the DQN steers, its nine
// Q-values as a compass around the robot (qcompass.js).

import { caseText } from "./hud.js";
import { compassBars, drawCompass } from "./qcompass.js";

const COLORS = {
  robot: "#3fb950", target: "#ffb000", waypoint: "#b48cff", inflate: "#ff6b6b",
  pending: "#cfd8dc", rejected: "#f85149", path: "#ffffff", zone: "#9be7ff", escape: "#ff4fd8",
};
const CASING = "rgba(0,0,0,.85)";

/** Robot [x, y] from telemetry: `robot: {x, y}` or top-level `x`, `y`; null when lost. */
export function robotOf(tel) {
  if (!tel) return null;
  const src = tel.robot && typeof tel.robot === "object" ? tel.robot : tel;
  return Number.isFinite(src.x) && Number.isFinite(src.y) ? [src.x, src.y] : null;
}

/** Obstacles from telemetry as [{id, x, y, r}] (accepts {center:[x,y], radius} or {x, y, r}). */
export function obstaclesOf(telemetry) {
  const list = telemetry && Array.isArray(telemetry.obstacles) ? telemetry.obstacles : [];
  return list
    .map((o) => {
      const [x, y] = Array.isArray(o.center) ? o.center : [o.x, o.y];
      return { id: o.id, x, y, r: o.radius ?? o.r ?? 0 };
    })
    .filter((o) => Number.isFinite(o.x) && Number.isFinite(o.y) && o.id !== undefined);
}

function circle(ctx, x, y, r, color, { dash = null, width = 2, fill = null } = {}) {
  ctx.beginPath();
  ctx.arc(x, y, Math.max(1, r), 0, Math.PI * 2);
  if (fill) {
    ctx.fillStyle = fill;
    ctx.fill();
  }
  ctx.setLineDash(dash || []);
  ctx.lineWidth = width;
  ctx.strokeStyle = color;
  ctx.stroke();
  ctx.setLineDash([]);
}

function label(ctx, x, y, text, color, halo = "#000") {
  ctx.font = "bold 13px system-ui, sans-serif";
  ctx.textAlign = "center";
  ctx.textBaseline = "middle";
  ctx.lineWidth = 3;
  ctx.strokeStyle = halo;
  ctx.strokeText(text, x, y);
  ctx.fillStyle = color;
  ctx.fillText(text, x, y);
}

function diamond(ctx, x, y, s, color, dash, fill = null) {
  ctx.beginPath();
  ctx.moveTo(x, y - s);
  ctx.lineTo(x + s, y);
  ctx.lineTo(x, y + s);
  ctx.lineTo(x - s, y);
  ctx.closePath();
  if (fill) {
    ctx.fillStyle = fill;
    ctx.fill();
  }
  ctx.setLineDash(dash || []);
  ctx.lineWidth = 2;
  ctx.strokeStyle = color;
  ctx.stroke();
  ctx.setLineDash([]);
}

/** Targets: reached ones filled with a check mark, the current one with a thick ring. */
function drawTargets(ctx, t, targets, gamma, reached, active) {
  targets.forEach(([x, y], i) => {
    const [sx, sy] = t.toScreen(x, y);
    const done = i < reached;
    const current = active && i === reached;
    circle(ctx, sx, sy, gamma * t.scale, COLORS.target, { dash: done ? null : [4, 4], width: current ? 2 : 1 });
    if (done) {
      circle(ctx, sx, sy, 11, "#000", { fill: COLORS.target, width: 1 });
      label(ctx, sx, sy, "✓", "#000", "#ffb000");
      label(ctx, sx + 18, sy - 12, String(i + 1), COLORS.target);
    } else {
      circle(ctx, sx, sy, current ? 13 : 11, COLORS.target, { fill: "rgba(0,0,0,.55)", width: current ? 4 : 2 });
      label(ctx, sx, sy, String(i + 1), COLORS.target);
    }
  });
}

function drawWaypoints(ctx, t, waypoints, reached) {
  waypoints.forEach(([x, y], i) => {
    const [sx, sy] = t.toScreen(x, y);
    const done = i < reached;
    diamond(ctx, sx, sy, 9, COLORS.waypoint, null, done ? COLORS.waypoint : null);
    if (done) label(ctx, sx, sy, "✓", "#000", COLORS.waypoint);
    label(ctx, sx + 16, sy - 10, `w${i + 1}`, COLORS.waypoint);
  });
}

function drawZones(ctx, t, obstacles, inflation, R, preview) {
  for (const o of obstacles) {
    const delta = preview && preview.id === o.id ? preview.delta : inflation[String(o.id)];
    const selected = preview && preview.id === o.id;
    if (!delta && !selected) continue;
    const [sx, sy] = t.toScreen(o.x, o.y);
    const base = (o.r + R) * t.scale;
    circle(ctx, sx, sy, base, COLORS.inflate, { dash: [3, 3], width: 1 });
    circle(ctx, sx, sy, base + (delta || 0) * t.scale, COLORS.inflate, {
      width: selected ? 3 : 2, fill: "rgba(255,107,107,.18)",
      dash: selected && preview.pending ? [6, 4] : null,
    });
    label(ctx, sx, sy - base - (delta || 0) * t.scale - 10, `δ ${Math.round(delta || 0)}`,
      COLORS.inflate);
  }
}

/** ✕ at a rejected click: red on a dark casing. */
function cross(ctx, x, y, s) {
  for (const [style, w] of [[CASING, 6], [COLORS.rejected, 3]]) {
    ctx.beginPath();
    ctx.moveTo(x - s, y - s);
    ctx.lineTo(x + s, y + s);
    ctx.moveTo(x + s, y - s);
    ctx.lineTo(x - s, y + s);
    ctx.lineWidth = w;
    ctx.strokeStyle = style;
    ctx.stroke();
  }
}

function drawPending(ctx, t, pending, counts) {
  const next = { ...counts };
  for (const p of pending) {
    const [sx, sy] = t.toScreen(p.x, p.y);
    const color = p.status === "rejected" ? COLORS.rejected : COLORS.pending;
    if (p.status === "rejected") cross(ctx, sx, sy, 9);
    if (p.kind === "target") {
      next.target += 1;
      circle(ctx, sx, sy, 11, color, { dash: [3, 3] });
      label(ctx, sx, sy, String(next.target), color);
    } else if (p.kind === "waypoint") {
      diamond(ctx, sx, sy, 9, color, [3, 3]);
    } else {
      circle(ctx, sx, sy, 16, color, { dash: [3, 3] });
      ctx.beginPath();
      ctx.moveTo(sx - 6, sy);
      ctx.lineTo(sx + 6, sy);
      ctx.moveTo(sx, sy - 6);
      ctx.lineTo(sx, sy + 6);
      ctx.strokeStyle = color;
      ctx.stroke();
    }
  }
}

/** A polyline [[x, y], …] in screen px: a dark casing under a bright core. */
function casedLine(ctx, pts, color, width) {
  ctx.lineJoin = "round";
  ctx.lineCap = "round";
  for (const [style, w] of [[CASING, width + 4], [color, width]]) {
    ctx.beginPath();
    pts.forEach(([x, y], i) => (i ? ctx.lineTo(x, y) : ctx.moveTo(x, y)));
    ctx.lineWidth = w;
    ctx.strokeStyle = style;
    ctx.stroke();
  }
}

const PATH_DOT_PX = 40; // screen spacing of the path's dots [CSS px]

/** Points every `step` CSS px along a screen polyline, short of its last `step / 2`. */
export function pointsAlong(pts, step) {
  const out = [];
  const legs = pts.slice(1).map((b, i) => [pts[i], b, Math.hypot(b[0] - pts[i][0], b[1] - pts[i][1])]);
  const total = legs.reduce((sum, [, , len]) => sum + len, 0);
  let start = 0; // arc length at the current leg's start
  let k = 0;
  for (let at = step; at < total - step / 2; at += step) {
    while (start + legs[k][2] < at) start += legs[k++][2];
    const [[ax, ay], [bx, by], len] = legs[k];
    const f = (at - start) / len;
    out.push([ax + f * (bx - ax), ay + f * (by - ay)]);
  }
  return out;
}

/** The planned path (telemetry `path` [px]): solid, with a dot every 40 CSS px along it. */
function drawPath(ctx, t, path) {
  const pts = (path || []).map(([x, y]) => t.toScreen(x, y));
  if (pts.length < 2) return 0;
  casedLine(ctx, pts, COLORS.path, 2.5);
  for (const [x, y] of pointsAlong(pts, PATH_DOT_PX)) {
    circle(ctx, x, y, 3.5, CASING, { fill: COLORS.path, width: 1.5 });
  }
  return pts.length;
}

/** Every obstacle's safety zone r + R (the inflated ones are drawn by drawZones). */
function drawSafetyZones(ctx, t, obstacles, inflation, R, preview) {
  let n = 0;
  for (const o of obstacles) {
    if (inflation[String(o.id)] || (preview && preview.id === o.id)) continue;
    const [sx, sy] = t.toScreen(o.x, o.y);
    const r = (o.r + R) * t.scale;
    circle(ctx, sx, sy, r, CASING, { width: 3 });
    circle(ctx, sx, sy, r, COLORS.zone, { width: 1.25, dash: [5, 4] });
    n += 1;
  }
  return n;
}

/** A text box (dark, bordered) centred at (x, y), kept inside the canvas. */
function tag(ctx, x, y, text, color) {
  ctx.font = "bold 13px system-ui, sans-serif";
  const w = ctx.measureText(text).width + 14;
  const h = 22;
  const cw = ctx.canvas.clientWidth || ctx.canvas.width;
  const ch = ctx.canvas.clientHeight || ctx.canvas.height;
  const left = Math.max(2, Math.min(cw - w - 2, x - w / 2));
  const top = Math.max(2, Math.min(ch - h - 2, y - h / 2));
  ctx.fillStyle = "rgba(20,4,18,.92)";
  ctx.fillRect(left, top, w, h);
  ctx.lineWidth = 2;
  ctx.strokeStyle = color;
  ctx.strokeRect(left, top, w, h);
  ctx.textAlign = "left";
  ctx.textBaseline = "middle";
  ctx.fillStyle = "#fff";
  ctx.fillText(text, left + 7, top + h / 2 + 0.5);
}

/** The zone that triggered the escape case, with the case in words; near the robot when the
 * image border (or no known zone) triggered it.  Returns the label, or null. */
function drawEscape(ctx, t, tel, robot) {
  const text = caseText(tel?.case);
  if (!text) return null;
  const zone = tel.escape_zone;
  if (zone && Array.isArray(zone.center)) {
    const [sx, sy] = t.toScreen(...zone.center);
    const r = Math.max(6, zone.radius * t.scale);
    circle(ctx, sx, sy, r, CASING, { width: 7 });
    circle(ctx, sx, sy, r, COLORS.escape, { width: 3.5, dash: [10, 6], fill: "rgba(255,79,216,.16)" });
    tag(ctx, sx, sy - r - 16, text, COLORS.escape);
  } else if (robot) {
    const [sx, sy] = t.toScreen(...robot);
    tag(ctx, sx, sy - 34, text, COLORS.escape);
  }
  return text;
}

const COMPASS_REACH_PX = 34; // the longest Q bar beyond the robot's ring [CSS px]

/** Draw every marker; `s` is the app state (server status, telemetry, pending, preview).
 * Returns what was drawn ({path: vertices, zones, escape: label or null, compass: bars}). */
export function drawOverlay(ctx, t, s) {
  const server = s.server || {};
  const params = server.params || {};
  const R = params.robot_radius ?? 0;
  const obstacles = obstaclesOf(s.telemetry);
  const zones = drawSafetyZones(ctx, t, obstacles, server.inflation || {}, R, s.inflatePreview);
  drawZones(ctx, t, obstacles, server.inflation || {}, R, s.inflatePreview);
  const escape = drawEscape(ctx, t, s.telemetry, s.robot);
  const path = drawPath(ctx, t, s.telemetry?.path);
  const reached = s.reached || { targets: 0, waypoints: 0 };
  drawWaypoints(ctx, t, server.waypoints || [], reached.waypoints);
  drawTargets(ctx, t, server.targets || [], params.arrival_radius ?? 0, reached.targets,
    ["running", "paused"].includes(server.state));
  const robot = s.robot;
  let compass = 0;
  if (robot) {
    const [sx, sy] = t.toScreen(robot[0], robot[1]);
    const r = Math.max(8, R * t.scale + 4);
    circle(ctx, sx, sy, r, CASING, { width: 5 });
    circle(ctx, sx, sy, r, COLORS.robot, { width: 2.5 });
    compass = drawCompass(ctx, sx, sy, compassBars(s.telemetry?.policy), r, COMPASS_REACH_PX);
  }
  const counts = { target: (server.targets || []).length };
  drawPending(ctx, t, s.pending || [], counts);
  return { path, zones, escape, compass };
}
