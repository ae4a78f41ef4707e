// @ts-check
// The live canvas: draws the newest frame with zoom (wheel) and pan (drag) and hands clicks
// to the caller in frame pixels.  Overlays are drawn by a callback in screen space (the frame
// itself is the camera's, with nothing burned in); what it drew goes to `data-overlay`.

import { ViewTransform } from "./geometry.js";

const DRAG_PX = 4; // a press that moves further is a pan, not a click

export class LiveView {
  constructor(canvas, { onClick, onWheel, drawOverlay, onViewChange }) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.t = new ViewTransform();
    this.bitmap = null;
    this.mask = null; // the segmentation mask shown over (overlay) or instead of (mask) the frame
    this.maskMode = "raw";
    this.frameSize = null; // [w, h] in frame px (server coordinates)
    this.hooks = { onClick, onWheel, drawOverlay, onViewChange };
    this.cssSize = [0, 0];
    this.dirty = true;
    this.press = null;
    this.bind();
    new ResizeObserver(() => this.resize()).observe(canvas);
    this.resize();
    requestAnimationFrame(() => this.loop());
  }

  bind() {
    const c = this.canvas;
    c.addEventListener("wheel", (e) => this.wheel(e), { passive: false });
    c.addEventListener("pointerdown", (e) => {
      if (e.button !== 0 && e.button !== 1) return;
      c.setPointerCapture(e.pointerId);
      this.press = { x: e.clientX, y: e.clientY, lastX: e.clientX, lastY: e.clientY, moved: false };
    });
    c.addEventListener("pointermove", (e) => {
      const p = this.press;
      if (!p) return;
      if (!p.moved && Math.hypot(e.clientX - p.x, e.clientY - p.y) > DRAG_PX) p.moved = true;
      if (p.moved) {
        c.classList.add("panning");
        this.t.pan(e.clientX - p.lastX, e.clientY - p.lastY);
        this.changed();
      }
      p.lastX = e.clientX;
      p.lastY = e.clientY;
    });
    c.addEventListener("pointerup", (e) => {
      const p = this.press;
      this.press = null;
      c.classList.remove("panning");
      if (!p || p.moved || !this.frameSize) return;
      const [cx, cy] = this.local(e);
      const [x, y] = this.t.toFrame(cx, cy);
      this.hooks.onClick?.(x, y, e);
    });
    c.addEventListener("pointercancel", () => (this.press = null));
  }

  local(e) {
    const r = this.canvas.getBoundingClientRect();
    return [e.clientX - r.left, e.clientY - r.top];
  }

  wheel(e) {
    e.preventDefault();
    if (this.hooks.onWheel?.(e)) return; // the mode consumed it (e.g. inflation δ)
    const [cx, cy] = this.local(e);
    this.t.zoomAt(cx, cy, Math.exp(-e.deltaY * 0.0015));
    this.changed();
  }

  zoomBy(factor) {
    const [w, h] = this.cssSize;
    this.t.zoomAt(w / 2, h / 2, factor);
    this.changed();
  }

  fit() {
    if (!this.frameSize) return;
    this.t.fit(...this.cssSize, ...this.frameSize);
    this.changed();
  }

  setFrameSize(w, h) {
    if (this.frameSize && this.frameSize[0] === w && this.frameSize[1] === h) return;
    this.frameSize = [w, h];
    this.fit();
  }

  setBitmap(bitmap) {
    this.bitmap?.close?.();
    this.bitmap = bitmap;
    this.dirty = true;
  }

  /** The mask to show (`mode` mask: instead of the frame; overlay: screened over it, so its
   * black adds nothing; raw: none): an ImageBitmap or a canvas. */
  setMask(bitmap, mode) {
    if (this.mask && this.mask !== bitmap) this.mask.close?.();
    this.mask = bitmap;
    this.maskMode = mode;
    this.canvas.dataset.view = mode;
    if (bitmap) this.canvas.dataset.maskW = String(bitmap.width);
    this.dirty = true;
  }

  resize() {
    const r = this.canvas.getBoundingClientRect();
    const dpr = window.devicePixelRatio || 1;
    const [ow, oh] = this.cssSize;
    this.cssSize = [r.width, r.height];
    this.canvas.width = Math.max(1, Math.round(r.width * dpr));
    this.canvas.height = Math.max(1, Math.round(r.height * dpr));
    if (this.frameSize) {
      if (ow && oh) this.t.resize(ow, oh, r.width, r.height, ...this.frameSize);
      else this.t.fit(r.width, r.height, ...this.frameSize);
    }
    this.changed();
  }

  changed() {
    this.dirty = true;
    const c = this.canvas;
    c.dataset.scale = this.t.scale.toFixed(6);
    c.dataset.tx = this.t.tx.toFixed(3);
    c.dataset.ty = this.t.ty.toFixed(3);
    c.dataset.zoom = this.t.zoom.toFixed(4);
    if (this.frameSize) [c.dataset.frameW, c.dataset.frameH] = this.frameSize.map(String);
    this.hooks.onViewChange?.(this.t);
  }

  loop() {
    if (this.dirty) {
      this.dirty = false;
      this.draw();
    }
    requestAnimationFrame(() => this.loop());
  }

  draw() {
    const { ctx, canvas } = this;
    const dpr = canvas.width / Math.max(1, this.cssSize[0]);
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = "#000";
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    const mask = this.maskMode === "raw" ? null : this.mask;
    if (this.frameSize) {
      const [fw, fh] = this.frameSize;
      const s = this.t.scale;
      ctx.imageSmoothingEnabled = this.t.zoom < 3;
      // the mask view shows the frame only until its first mask arrives
      if (this.bitmap && !(mask && this.maskMode === "mask")) {
        ctx.drawImage(this.bitmap, this.t.tx, this.t.ty, fw * s, fh * s);
      }
      if (mask) { // mask: instead of the frame; overlay: its tint screened over the frame
        ctx.imageSmoothingEnabled = false;
        if (this.maskMode === "overlay") {
          ctx.globalCompositeOperation = "screen";
          ctx.globalAlpha = 0.65; // the cells' own texture shows through
        }
        ctx.drawImage(mask, this.t.tx, this.t.ty, fw * s, fh * s);
        ctx.globalCompositeOperation = "source-over";
        ctx.globalAlpha = 1;
      }
    }
    const drawn = this.hooks.drawOverlay?.(ctx, this.t);
    if (drawn) canvas.dataset.overlay = JSON.stringify(drawn); // what the overlay drew (tests)
  }
}
