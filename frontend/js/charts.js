// Thin helpers over uPlot (vendored from npm, global `uPlot`): themed charts that fit their box.

const PALETTE = ["#4cc2ff", "#ffb000", "#3fb950", "#b48cff", "#ff6b6b", "#7ee0d0", "#e6edf3"];
const AXIS = { stroke: "#9aa7b4", grid: { stroke: "#2a333d", width: 1 }, ticks: { stroke: "#2a333d" } };

export function seriesDefs(labels) {
  return labels.map((label, i) => ({ label, stroke: PALETTE[i % PALETTE.length], width: 1.5,
    spanGaps: true, points: { show: false } }));
}

/** Axis tick label: local wall-clock time hh:mm:ss. */
function clock(t) {
  return new Date(t * 1000).toLocaleTimeString([], { hour12: false });
}

/** A uPlot chart in `box` sized to it; `labels` name the y series. */
export function makeChart(box, title, labels, { time = true, yLabel = "", onCursor = null } = {}) {
  box.setAttribute("role", "figure");
  box.setAttribute("aria-label", `Plot: ${title}`);
  const rect = box.getBoundingClientRect();
  const opts = {
    title,
    width: Math.max(160, Math.floor(rect.width)),
    height: Math.max(90, Math.floor(rect.height) - (labels.length > 1 ? 44 : 30)),
    pxAlign: 0,
    cursor: { drag: { x: false, y: false } },
    legend: { show: labels.length > 1, live: true },
    scales: { x: { time } },
    axes: [{ ...AXIS, size: 28, ...(time ? { values: (u, splits) => splits.map(clock) } : {}) },
      { ...AXIS, label: yLabel, size: 46, labelSize: 14 }],
    series: [{}, ...seriesDefs(labels)],
    hooks: onCursor ? { setCursor: [(u) => onCursor(u)] } : {},
  };
  const data = [[], ...labels.map(() => [])];
  const chart = new window.uPlot(opts, data, box);
  const ro = new ResizeObserver(() => {
    const r = box.getBoundingClientRect();
    chart.setSize({ width: Math.max(160, Math.floor(r.width)), height: Math.max(90, Math.floor(r.height) - (labels.length > 1 ? 44 : 30)) });
  });
  ro.observe(box);
  chart.disconnect = () => ro.disconnect();
  return chart;
}
