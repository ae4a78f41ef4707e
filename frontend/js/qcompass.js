// @ts-check
// The DQN's view of a frame while it steers (telemetry `policy`, paper "RL-based escape"):
// a compass of nine bars around the robot, one per action (stay at the centre, then 0°, 45°,
// …, 315° in image axes, y down).  A bar's length is its Q relative to the frame's lowest and
// highest Q; an action the collision filter vetoed is drawn hollow and grey, the action taken
// (the allowed one of highest Q) is drawn thick.

const COLORS = { allowed: "#ffd166", taken: "#ff8c1a", vetoed: "#8b949e" };
const CASING = "rgba(0,0,0,.85)";

/**
 * @typedef {{ action: number, angle: number | null, length: number, allowed: boolean,
 *   taken: boolean }} Bar
 */

/**
 * The nine bars of a frame's `policy` ({q: number[9], allowed: boolean[9]}): `angle` [rad]
 * (null for stay), `length` in [0.15, 1] (the lowest Q 0.15 so that it stays visible; all
 * equal: 1), `taken` for the allowed action of highest Q (none when nothing is allowed).
 * @param {{ q?: number[], allowed?: boolean[] } | null | undefined} policy
 * @returns {Bar[]}
 */
export function compassBars(policy) {
  const q = policy?.q;
  const allowed = policy?.allowed;
  if (!Array.isArray(q) || !Array.isArray(allowed) || q.length !== 9 || allowed.length !== 9) return [];
  if (!q.every(Number.isFinite)) return [];
  const lo = Math.min(...q);
  const span = Math.max(...q) - lo;
  let taken = -1;
  for (let a = 0; a < 9; a += 1) if (allowed[a] && (taken < 0 || q[a] > q[taken])) taken = a;
  return q.map((v, a) => ({
    action: a,
    angle: a === 0 ? null : ((a - 1) * Math.PI) / 4,
    length: span > 0 ? 0.15 + (0.85 * (v - lo)) / span : 1,
    allowed: Boolean(allowed[a]),
    taken: a === taken,
  }));
}

/**
 * Draw the compass centred on the robot at screen (x, y), the longest bar `reach` CSS px
 * beyond the robot's ring of radius `inner`; returns the number of bars drawn.
 * @param {CanvasRenderingContext2D} ctx
 * @param {number} x
 * @param {number} y
 * @param {Bar[]} bars
 * @param {number} inner
 * @param {number} reach
 */
export function drawCompass(ctx, x, y, bars, inner, reach) {
  for (const bar of bars) {
    const color = bar.taken ? COLORS.taken : bar.allowed ? COLORS.allowed : COLORS.vetoed;
    const width = bar.taken ? 7 : 4;
    ctx.setLineDash(bar.allowed ? [] : [3, 3]);
    if (bar.angle === null) {
      const r = 3 + 5 * bar.length; // stay: a dot whose size is its Q
      for (const [c, w] of [[CASING, width / 2 + 2], [color, width / 2]]) {
        ctx.beginPath();
        ctx.arc(x, y, r, 0, Math.PI * 2);
        ctx.lineWidth = Number(w);
        ctx.strokeStyle = String(c);
        ctx.stroke();
      }
      continue;
    }
    const dx = Math.cos(bar.angle);
    const dy = Math.sin(bar.angle);
    const a = inner + 3;
    const b = inner + 3 + reach * bar.length;
    for (const [c, w] of [[CASING, width + 3], [color, width]]) {
      ctx.beginPath();
      ctx.moveTo(x + a * dx, y + a * dy);
      ctx.lineTo(x + b * dx, y + b * dy);
      ctx.lineWidth = Number(w);
      ctx.strokeStyle = String(c);
      ctx.stroke();
    }
  }
  ctx.setLineDash([]);
  return bars.length;
}
