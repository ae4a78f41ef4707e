// @ts-check
// The image scale (README "Camera"): the µm/px in use, set by hand, measured on the live view
// (Measure…, then drag across a feature of known size and give its size in µm) or chosen from
// the rig's objectives (the Objective list), sent as PUT /api/camera/scale.  The server pushes
// a new serverInfo to every page, so the HUD's scale bar, the plots' µm/s and the next run's
// record follow.

import { get, put } from "./api.js";
import { $ } from "./dom.js";
import { toast } from "./toast.js";

const MIN_PX = 5; // a shorter drag measures nothing [frame px]

export class ScaleTool {
  constructor(store, view) {
    this.store = store;
    this.view = view;
    this.measuring = false;
    this.line = null; // {a: [x, y], b: [x, y]} [frame px] while dragging or once drawn
    this.dragging = false;
    this.bind();
    const base = view.hooks.drawOverlay;
    view.hooks.drawOverlay = (ctx, t) => {
      const drawn = base?.(ctx, t);
      this.draw(ctx, t);
      return drawn;
    };
  }

  bind() {
    $("camera-panel").addEventListener("toggle", () => $("camera-panel").open && this.refresh());
    $("cam-scale-set").addEventListener("click", () => this.send(Number($("cam-scale").value)));
    $("cam-objective").addEventListener("change", () => {
      const name = /** @type {HTMLSelectElement} */ ($("cam-objective")).value;
      if (name) this.put({ objective: name });
    });
    $("cam-measure").addEventListener("click", () => this.arm(!this.measuring));
    $("cam-measure-apply").addEventListener("click", () => {
      const um = Number($("cam-measure-um").value);
      const px = this.length();
      if (!(um > 0) || !(px >= MIN_PX)) {
        toast("Give the feature's size in µm (a positive number)");
        return;
      }
      this.send(um / px);
      this.arm(false);
    });
    const c = this.view.canvas;
    const at = (e) => {
      const r = c.getBoundingClientRect();
      return this.view.t.toFrame(e.clientX - r.left, e.clientY - r.top);
    };
    // capture phase: while measuring, the drag draws the line instead of panning the view
    c.addEventListener("pointerdown", (e) => {
      if (!this.measuring || e.button !== 0) return;
      e.stopImmediatePropagation();
      c.setPointerCapture(e.pointerId);
      const p = at(e);
      this.line = { a: p, b: p };
      this.dragging = true;
    }, { capture: true });
    c.addEventListener("pointermove", (e) => {
      if (!this.measuring || !this.dragging) return;
      e.stopImmediatePropagation();
      this.line.b = at(e);
      this.view.dirty = true;
    }, { capture: true });
    c.addEventListener("pointerup", (e) => {
      if (!this.measuring || !this.dragging) return;
      e.stopImmediatePropagation();
      this.dragging = false;
      this.line.b = at(e);
      this.view.dirty = true;
      const px = this.length();
      $("cam-measure-px").textContent = px >= MIN_PX ? `${px.toFixed(1)} px long; its size:` : "drag further";
      $("cam-measure-form").hidden = px < MIN_PX;
      if (px >= MIN_PX) $("cam-measure-um").focus();
    }, { capture: true });
  }

  length() {
    const l = this.line;
    return l ? Math.hypot(l.b[0] - l.a[0], l.b[1] - l.a[1]) : 0;
  }

  arm(on) {
    this.measuring = on;
    $("cam-measure").setAttribute("aria-pressed", String(on));
    $("cam-measure").textContent = on ? "Cancel measuring" : "Measure…";
    $("cam-measure-form").hidden = true;
    $("cam-measure-hint").hidden = !on;
    if (!on) this.line = null;
    this.view.dirty = true;
  }

  async send(umPerPx) {
    if (!(umPerPx > 0)) {
      toast("The scale must be a positive number of µm per pixel");
      return;
    }
    await this.put({ um_per_px: Number(umPerPx.toPrecision(6)) });
  }

  /** PUT the scale: `{um_per_px}` or `{objective}` (a preset's name). */
  async put(body) {
    try {
      this.show(await put("/api/camera/scale", body));
    } catch (err) {
      toast(`Scale refused: ${err.detail || err.message}`);
      this.refresh();
    }
  }

  async refresh() {
    try {
      this.show(await get("/api/camera/scale"));
    } catch {
      /* the link: retried when the panel opens again */
    }
  }

  show(scale) {
    if (document.activeElement !== $("cam-scale")) $("cam-scale").value = String(scale.um_per_px);
    $("cam-scale-source").textContent = scale.objective ? `µm/px (${scale.objective})`
      : scale.um_per_px === scale.rig_um_per_px ? "µm/px (the rig's)" : `µm/px (rig: ${scale.rig_um_per_px})`;
    const select = /** @type {HTMLSelectElement} */ ($("cam-objective"));
    const names = (scale.objectives || []).map((o) => o.name).join("\n");
    if (select.dataset.names !== names) { // the rig's list, once
      select.dataset.names = names;
      select.replaceChildren(new Option("by hand", ""), ...(scale.objectives || []).map(
        (o) => new Option(`${o.name} (${o.magnification}×, ${o.um_per_px} µm/px)`, o.name)));
    }
    select.value = scale.objective ?? "";
    $("cam-objective-um").textContent = scale.objective ? "preset" : "";
  }

  /** The measuring line over the view, with its length in px. */
  draw(ctx, t) {
    const l = this.line;
    if (!this.measuring || !l) return;
    const [ax, ay] = t.toScreen(...l.a);
    const [bx, by] = t.toScreen(...l.b);
    ctx.save();
    ctx.lineWidth = 2;
    ctx.strokeStyle = "#ffb000";
    ctx.setLineDash([6, 4]);
    ctx.beginPath();
    ctx.moveTo(ax, ay);
    ctx.lineTo(bx, by);
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.fillStyle = "#ffb000";
    ctx.font = "12px system-ui, sans-serif";
    ctx.fillText(`${this.length().toFixed(1)} px`, bx + 6, by - 6);
    ctx.restore();
  }

  render(s) {
    for (const id of ["cam-scale", "cam-scale-set", "cam-measure", "cam-measure-apply", "cam-objective"]) {
      /** @type {HTMLInputElement | HTMLButtonElement} */ ($(id)).disabled = !s.canControl;
    }
  }
}
