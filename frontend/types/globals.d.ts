// Globals of the dashboard page that TypeScript cannot see from the ES modules themselves.

interface Window {
  /** uPlot, loaded as a classic script (vendor/uPlot.iife.min.js) before the modules run. */
  uPlot: typeof import("uplot");
  /** The live page's objects, for the console, debugging and the browser tests (main.js). */
  parkour: Record<string, unknown>;
}

/**
 * The element type of each id that `$` (dom.js) is asked for and that is more than an
 * HTMLElement (index.html, and the run page's markup in runs.js); other ids are HTMLElement.
 */
interface PageElements {
  "proto-load-panel": HTMLDetailsElement;
  "proto-example": HTMLSelectElement;
  "proto-text": HTMLTextAreaElement;
  "proto-start": HTMLButtonElement;
  "pump-panel": HTMLDetailsElement;
  "pump-rate": HTMLInputElement;
  "pump-set": HTMLButtonElement;
  "pump-stop": HTMLButtonElement;
  "csv-download": HTMLAnchorElement;
  "estop": HTMLButtonElement;
  "estop-clear": HTMLButtonElement;
  "ev-filter": HTMLInputElement;
  "hud-toggle": HTMLButtonElement;
  "inflate-delta": HTMLInputElement;
  "inflate-value": HTMLOutputElement;
  "lease-notice-ok": HTMLButtonElement;
  "lease-release": HTMLButtonElement;
  "lease-take": HTMLButtonElement;
  "live-canvas": HTMLCanvasElement;
  "cam-auto": HTMLButtonElement;
  "cam-auto_exposure": HTMLInputElement;
  "cam-histogram": HTMLCanvasElement;
  "cam-measure-um": HTMLInputElement;
  "cam-scale": HTMLInputElement;
  "camera-panel": HTMLDetailsElement;
  "field-form": HTMLFormElement;
  "manual-assist": HTMLInputElement;
  "manual-speed": HTMLInputElement;
  "manual-speed-value": HTMLOutputElement;
  "manual-start": HTMLButtonElement;
  "nav-live": HTMLAnchorElement;
  "nav-runs": HTMLAnchorElement;
  "notify-toggle": HTMLButtonElement;
  "outcome-link": HTMLAnchorElement;
  "outcome-ok": HTMLButtonElement;
  "params-form": HTMLFormElement;
  "plot-window": HTMLSelectElement;
  "replay-img": HTMLImageElement;
  "replay-overlay": HTMLCanvasElement;
  "replay-play": HTMLButtonElement;
  "replay-scrub": HTMLInputElement;
  "replay-speed": HTMLSelectElement;
  "run-annotate": HTMLFormElement;
  "run-note": HTMLInputElement;
  "run-note-edit": HTMLTextAreaElement;
  "run-pause": HTMLButtonElement;
  "run-start": HTMLButtonElement;
  "run-stop": HTMLButtonElement;
  "run-tags-edit": HTMLInputElement;
  "runs-controller": HTMLSelectElement;
  "runs-refresh": HTMLButtonElement;
  "runs-status": HTMLSelectElement;
  "runs-table": HTMLTableElement;
  "runs-text": HTMLInputElement;
  "takeover-dialog": HTMLDialogElement;
  "takeover-form": HTMLFormElement;
  "takeover-reason": HTMLInputElement;
  "token-form": HTMLFormElement;
  "token-input": HTMLInputElement;
  "token-save": HTMLButtonElement;
  "zoom-fit": HTMLButtonElement;
}
