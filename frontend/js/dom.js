// @ts-check
// DOM helpers shared by every panel: the one HTML-escaping function (use it for every value
// interpolated into markup; prefer textContent where no markup is needed) and clock formats.

/**
 * The page's element with this id, typed by `PageElements` (types/globals.d.ts).
 * @template {string} K
 * @param {K} id
 * @returns {K extends keyof PageElements ? PageElements[K] : HTMLElement}
 */
export const $ = (id) => /** @type {any} */ (document.getElementById(id));

const ENTITIES = { "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" };

/**
 * Escape a value for HTML text or a quoted attribute; null/undefined become "—".
 * @param {unknown} value
 * @returns {string}
 */
export function esc(value) {
  return String(value ?? "—").replace(/[&<>"']/g, (c) => ENTITIES[c]);
}

/** Wall-clock time of a Unix epoch [ms] as HH:MM:SS (local time). @param {number} ms */
export function clock(ms) {
  return new Date(ms).toLocaleTimeString([], { hour12: false });
}

/** An age [ms] in plain words: "0.4 s", "12 s", "3 min". @param {number} ms */
export function ageText(ms) {
  if (!Number.isFinite(ms) || ms < 0) return "—";
  if (ms < 10000) return `${(ms / 1000).toFixed(1)} s`;
  if (ms < 120000) return `${Math.round(ms / 1000)} s`;
  return `${Math.round(ms / 60000)} min`;
}
