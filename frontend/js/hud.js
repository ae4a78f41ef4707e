// @ts-check
// The HUD: a corner panel over the live view, drawn here from the telemetry (the stream carries
// the raw frame, so nothing is burned over the scene).  It shows the loop and stream rates,
// the robot (tracked/lost, position, speed), the controller and escape case in plain words,
// the per-stage times [ms] and a scale bar [µm].  Its text is a fixed CSS size, readable at
// any zoom.  Toggled by its button or H, remembered per browser (localStorage).  Also here:
// the notes a rejected click leaves at the clicked point (robot selection failures).

const STORAGE_KEY = "parkour.hud";
const CONTROLLERS = { none: "AGP only", rule: "AGP + rule", rl: "AGP + RL" };
const MODES = {
  global: "following the plan", escape: "escaping", hold: "holding: field off",
  arrived: "every target reached", idle: "idle: no target",
};
const CASES = {
  case_i: "Escape: obstacle ahead (Case I)",
  case_ii: "Escape: inside a safety zone (Case II)",
  rl: "Escape: learned policy (RL)",
  hold: "Escape: holding, no safe move",
};
const ROBOT = { tracking: "tracked", lost: "LOST (coils off)", unselected: "not selected" };
// Stage rows first in this order, then any other the server reports.
const STAGE_ORDER = ["pipeline", "perception", "navigate", "plan", "escape", "coils"];
const REFUSED = { robot: "Robot not selected", target: "Target refused", waypoint: "Waypoint refused" };
const NICE_UM = [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000];

/** The escape case in plain words, or null when no escape controller steers. */
export function caseText(escapeCase) {
  if (!escapeCase || escapeCase === "none") return null;
  return CASES[escapeCase] ?? `Escape: ${escapeCase}`;
}

/** The escape case in short ("I", "II", "RL", "hold"), or null; the HUD has it in words. */
export function caseShort(escapeCase) {
  return { case_i: "I", case_ii: "II", rl: "RL", hold: "hold" }[escapeCase] ?? null;
}

/** The navigator's mode in plain words. */
export function modeText(mode) {
  return MODES[mode] ?? mode ?? "—";
}

/**
 * The scale bar: the largest round length [µm] whose bar is at most `maxCss` CSS px at the
 * view `scale` [CSS px per frame px]; null while µm/px is unknown.
 */
export function scaleBar(umPerPx, scale, maxCss = 120) {
  if (!(umPerPx > 0) || !(scale > 0)) return null;
  const cssPerUm = scale / umPerPx;
  const fits = NICE_UM.filter((um) => um * cssPerUm <= maxCss);
  const um = fits.length ? fits[fits.length - 1] : NICE_UM[0];
  return { um, css: um * cssPerUm, label: um >= 1000 ? `${um / 1000} mm` : `${um} µm` };
}

/** [name, "1.23"] rows of the per-stage times [ms], the main stages first. */
export function stageRows(stageMs) {
  const entries = Object.entries(stageMs || {}).filter(([, v]) => Number.isFinite(v));
  const rank = (k) => (STAGE_ORDER.includes(k) ? STAGE_ORDER.indexOf(k) : STAGE_ORDER.length);
  entries.sort(([a], [b]) => rank(a) - rank(b) || a.localeCompare(b));
  return entries.map(([k, v]) => [k, v < 10 ? v.toFixed(2) : v.toFixed(1)]);
}

/** The robot line: state, position [px] and speed [µm/s]. */
export function robotText(tel, robot, speedUm) {
  const state = ROBOT[tel?.robot_state] ?? tel?.robot_state ?? "—";
  const at = robot ? ` at ${Math.round(robot[0])}, ${Math.round(robot[1])} px` : "";
  const speed = robot && Number.isFinite(speedUm) ? ` · ${Math.round(speedUm)} µm/s` : "";
  return `${state}${at}${speed}`;
}

const fps = (v) => (Number.isFinite(v) ? `${v.toFixed(1)} fps` : "—");

function setText(el, text) {
  if (el && el.textContent !== text) el.textContent = text;
}

export class Hud {
  /** `root` the panel, `button` its toggle; `storage` defaults to the browser's localStorage. */
  constructor(root, button, storage = globalThis.localStorage) {
    this.root = root;
    this.button = button;
    this.storage = storage;
    this.scale = NaN;
    this.last = null;
    const saved = this.read();
    const narrow = typeof matchMedia === "function" && matchMedia("(max-width: 600px)").matches;
    this.setOpen(saved === null ? !narrow : saved === "open", false);
    button.addEventListener("click", () => this.toggle());
  }

  read() {
    try {
      return this.storage?.getItem(STORAGE_KEY) ?? null;
    } catch {
      return null; // storage disabled: the HUD still works, unremembered
    }
  }

  get open() {
    return !this.root.hidden;
  }

  setOpen(open, remember = true) {
    this.root.hidden = !open;
    this.button.setAttribute("aria-pressed", String(open));
    if (remember) {
      try {
        this.storage?.setItem(STORAGE_KEY, open ? "open" : "closed");
      } catch {
        /* storage disabled */
      }
    }
    if (open && this.last) this.render(this.last);
  }

  toggle() {
    this.setOpen(!this.open);
  }

  /** The view's scale [CSS px per frame px] changed: redraw the scale bar. */
  setScale(scale) {
    this.scale = scale;
    if (this.open && this.last) this.renderScale(this.last);
  }

  render(s) {
    this.last = s;
    if (!this.open) return;
    const q = (name) => this.root.querySelector(`[data-hud="${name}"]`);
    const tel = s.telemetry || {};
    setText(q("fps"), `loop ${fps(tel.fps)} · stream ${fps(s.streamFps)}`);
    setText(q("robot"), robotText(tel, s.robot, s.speedUm));
    const controller = s.server?.params?.controller;
    setText(q("controller"), `${CONTROLLERS[controller] ?? controller ?? "—"} · ${modeText(tel.mode)}`);
    const escape = caseText(tel.case);
    const line = q("case");
    line.hidden = !escape;
    setText(line, escape ?? "");
    this.renderStages(q("stages"), stageRows(tel.stage_ms));
    this.renderScale(s);
    this.root.dataset.stale = String(Boolean(tel.stale));
  }

  renderStages(dl, rows) {
    const key = rows.map(([k]) => k).join(",");
    if (dl.dataset.keys !== key) {
      dl.replaceChildren(...rows.flatMap(([k]) => {
        const dt = document.createElement("dt");
        const dd = document.createElement("dd");
        dt.textContent = k;
        dd.dataset.stage = k;
        return [dt, dd];
      }));
      dl.dataset.keys = key;
    }
    for (const [k, v] of rows) setText(dl.querySelector(`dd[data-stage="${k}"]`), v);
  }

  renderScale(s) {
    const bar = scaleBar(s.info?.um_per_px ?? s.umPerPx, this.scale);
    const el = this.root.querySelector('[data-hud="scale"]');
    el.hidden = !bar;
    if (!bar) return;
    el.querySelector(".hud-bar").style.width = `${bar.css.toFixed(1)}px`;
    setText(el.querySelector(".hud-scale-label"), bar.label);
    el.dataset.um = String(bar.um);
  }
}

/**
 * Notes at the clicked point for rejected clicks (`pending` items with `status: "rejected"`
 * and a `reason`), placed in `layer` (over the canvas) through the view transform `t`.
 */
export function renderClickNotes(layer, pending, t) {
  const notes = pending.filter((p) => p.status === "rejected" && p.reason);
  const keep = new Set(notes.map((p) => String(p.id)));
  for (const el of [...layer.children]) if (!keep.has(el.dataset.id)) el.remove();
  for (const p of notes) {
    let el = layer.querySelector(`[data-id="${p.id}"]`);
    if (!el) {
      el = document.createElement("div");
      el.className = "click-note";
      el.setAttribute("role", "alert");
      el.dataset.id = String(p.id);
      el.dataset.kind = p.kind;
      el.textContent = `✕ ${REFUSED[p.kind] ?? "Refused"}: ${p.reason}`;
      layer.append(el);
    }
    const [sx, sy] = t.toScreen(p.x, p.y);
    el.style.left = `${sx.toFixed(1)}px`;
    el.style.top = `${sy.toFixed(1)}px`;
  }
}
