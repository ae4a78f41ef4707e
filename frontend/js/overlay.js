// Client-side markers drawn over the frame (screen space, so they stay crisp at any zoom):
// robot, numbered targets with their arrival circle γ, waypoints, obstacle safety zones with
// inflation δ, and pending clicks (dashed) until the server confirms or rejects them.  Reached
// targets and waypoints are filled with a check mark (`s.reached`), the current target is bold.

const COLORS = {
  robot: "#3fb950", target: "#ffb000", waypoint: "#b48cff", inflate: "#ff6b6b",
  pending: "#cfd8dc", rejected: "#f85149",
};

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

function drawPending(ctx, t, pending, counts) {
  const next = { ...counts };
  for (const p of pending) {
    const [sx, sy] = t.toScreen(p.x, p.y);
    const color = p.status === "rejected" ? COLORS.rejected : COLORS.pending;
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

/** Draw every marker; `s` is the app state (server status, telemetry, pending, preview). */
export function drawOverlay(ctx, t, s) {
  const server = s.server || {};
  const params = server.params || {};
  const R = params.robot_radius ?? 0;
  drawZones(ctx, t, obstaclesOf(s.telemetry), server.inflation || {}, R, s.inflatePreview);
  const reached = s.reached || { targets: 0, waypoints: 0 };
  drawWaypoints(ctx, t, server.waypoints || [], reached.waypoints);
  drawTargets(ctx, t, server.targets || [], params.arrival_radius ?? 0, reached.targets,
    ["running", "paused"].includes(server.state));
  const robot = s.robot;
  if (robot) {
    const [sx, sy] = t.toScreen(robot[0], robot[1]);
    circle(ctx, sx, sy, Math.max(8, R * t.scale + 4), COLORS.robot, { width: 2 });
  }
  const counts = { target: (server.targets || []).length };
  drawPending(ctx, t, s.pending || [], counts);
}
