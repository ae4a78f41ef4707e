// @ts-check
// Thin helpers over uPlot (vendored from npm, global `uPlot`): themed charts that fit their box,
// wall-clock ticks spaced so their labels never touch, lines broken at null samples (never
// bridged across an idle gap), a legend that wraps instead of being clipped, and vertical event
// markers (target reached, escape, E-stop) drawn from `chart.markers`.

const PALETTE = ["#4cc2ff", "#ffb000", "#3fb950", "#b48cff", "#ff6b6b", "#7ee0d0", "#e6edf3"];
const AXIS = { stroke: "#9aa7b4", grid: { stroke: "#2a333d", width: 1 }, ticks: { stroke: "#2a333d" } };
const AXIS_FONT = "12px system-ui, -apple-system, sans-serif";
/** Tick steps [s] for wall-clock axes. */
export const TIME_STEPS = [1, 2, 5, 10, 15, 30, 60, 120, 300, 600, 900, 1800, 3600];
const LABEL_GAP_PX = 14;

/**
 * An event marker on a chart's x axis: `t` in the x scale's units (epoch [s], or run time [s]).
 * @typedef {{ t: number, kind: string, id?: number, [key: string]: unknown }} Marker
 */
/**
 * A uPlot chart made by `makeChart`: its markers, and `disconnect()` to stop following its box.
 * @typedef {import("uplot") & { markers: Marker[], disconnect: () => void }} Chart
 */

/** Marker looks by event kind: colour, dash and a short label drawn at the top. */
export const MARKERS = {
  target_reached: { color: "#ffb000", label: "T" },
  waypoint_reached: { color: "#b48cff", label: "W" },
  escape_enter: { color: "#ff6b6b", label: "E▸", dash: [4, 3] },
  escape_exit: { color: "#7ee0d0", label: "◂E", dash: [4, 3] },
  estop: { color: "#ff3b3b", label: "STOP" },
  run_started: { color: "#3fb950", label: "▶" },
  run_ended: { color: "#e6edf3", label: "■" },
};

export function seriesDefs(labels, { shown = null } = {}) {
  return labels.map((label, i) => ({ label, stroke: PALETTE[i % PALETTE.length], width: 1.5,
    dash: i >= PALETTE.length ? [5, 3] : undefined, spanGaps: false, points: { show: false },
    show: shown ? shown.includes(label) : true }));
}

/** The smallest step of TIME_STEPS leaving `labelPx` + a gap between tick labels. */
export function timeStep(rangeS, widthPx, labelPx, gapPx = LABEL_GAP_PX) {
  const need = (labelPx + gapPx) / Math.max(1, widthPx); // fraction of the width per tick
  return TIME_STEPS.find((s) => s / rangeS >= need) ?? TIME_STEPS[TIME_STEPS.length - 1];
}

/** Tick positions [s] at multiples of `step` within [min, max]. */
export function timeSplits(min, max, step) {
  const out = [];
  for (let t = Math.ceil(min / step) * step; t <= max; t += step) out.push(t);
  return out;
}

/** Axis tick label: local wall-clock time hh:mm:ss. */
function clock(t) {
  return new Date(t * 1000).toLocaleTimeString([], { hour12: false });
}

let labelWidth = null;
function clockLabelPx() {
  if (labelWidth === null) {
    const ctx = document.createElement("canvas").getContext("2d");
    ctx.font = AXIS_FONT;
    labelWidth = Math.ceil(ctx.measureText(clock(Date.now() / 1000).replace(/\d/g, "8")).width);
  }
  return labelWidth;
}

function drawMarkers(u) {
  const list = u.markers || [];
  if (!list.length) return;
  const { ctx, bbox } = u;
  const [min, max] = [u.scales.x.min, u.scales.x.max];
  ctx.save();
  ctx.font = `bold ${Math.round(10 * devicePixelRatio)}px system-ui, sans-serif`;
  ctx.textAlign = "center";
  ctx.textBaseline = "top";
  let lastX = -Infinity;
  let row = 0;
  for (const m of list) {
    if (!(m.t >= min && m.t <= max)) continue;
    const look = MARKERS[m.kind] || MARKERS.run_ended;
    const x = Math.round(u.valToPos(m.t, "x", true)) + 0.5;
    row = x - lastX < 26 * devicePixelRatio ? (row + 1) % 3 : 0; // close labels stack, not overlap
    lastX = x;
    ctx.strokeStyle = look.color;
    ctx.lineWidth = devicePixelRatio;
    ctx.setLineDash((look.dash || []).map((d) => d * devicePixelRatio));
    ctx.beginPath();
    ctx.moveTo(x, bbox.top);
    ctx.lineTo(x, bbox.top + bbox.height);
    ctx.stroke();
    ctx.fillStyle = look.color;
    ctx.fillText(m.label || look.label, x, bbox.top + 1 + row * 11 * devicePixelRatio);
  }
  ctx.restore();
}

/** Chart height for `box`: what the title and the (wrapping) legend leave. */
function plotHeight(box) {
  const r = box.getBoundingClientRect();
  const used = [...box.querySelectorAll(".u-title, .u-legend")].reduce((h, el) => h + el.offsetHeight, 0);
  return Math.max(60, Math.floor(r.height) - (used || 30) - 4);
}

/**
 * A uPlot chart in `box` sized to it; `labels` name the y series (`shown`: visible at first;
 * `styles`: per-series uPlot options over the defaults, e.g. points without a line).
 * @param {HTMLElement} box
 * @param {string} title
 * @param {string[]} labels
 * @returns {Chart}
 */
export function makeChart(box, title, labels, { time = true, yLabel = "", onCursor = null, shown = null, styles = null } = {}) {
  box.setAttribute("role", "figure");
  box.setAttribute("aria-label", `Plot: ${title}`);
  const rect = box.getBoundingClientRect();
  /** @type {import("uplot").Axis} */
  const xAxis = { ...AXIS, size: 28, font: AXIS_FONT };
  if (time) {
    xAxis.splits = (u, i, min, max) => timeSplits(min, max, timeStep(max - min, u.bbox.width / devicePixelRatio, clockLabelPx()));
    xAxis.values = (u, splits) => splits.map(clock);
  }
  const opts = {
    title,
    width: Math.max(160, Math.floor(rect.width)),
    height: Math.max(60, Math.floor(rect.height) - (labels.length > 1 ? 44 : 30)),
    pxAlign: 0,
    cursor: { drag: { x: false, y: false } },
    legend: { show: labels.length > 1, live: true },
    scales: { x: { time } },
    axes: [xAxis, { ...AXIS, font: AXIS_FONT, label: yLabel, size: 46, labelSize: 14 }],
    series: [{}, ...seriesDefs(labels, { shown }).map((d, i) => ({ ...d, ...(styles?.[i] || {}) }))],
    hooks: { draw: [drawMarkers], ...(onCursor ? { setCursor: [(u) => onCursor(u)] } : {}) },
  };
  /** @type {import("uplot").AlignedData} */
  const data = [[], ...labels.map(() => [])];
  const chart = /** @type {Chart} */ (new window.uPlot(opts, data, box));
  chart.markers = [];
  const fit = () => {
    const r = box.getBoundingClientRect();
    const size = { width: Math.max(160, Math.floor(r.width)), height: plotHeight(box) };
    if (size.width !== chart.width || size.height !== chart.height) chart.setSize(size);
  };
  fit(); // the legend's real height is known only now
  const ro = new ResizeObserver(fit);
  ro.observe(box);
  chart.disconnect = () => ro.disconnect();
  return chart;
}
