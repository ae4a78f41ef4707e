// @ts-check
// View transform for the live canvas: frame pixels [px] ↔ CSS pixels of the canvas.
// screen = t + frame · scale, so a click maps back exactly at any zoom and pan.

export const MIN_ZOOM = 0.5; // relative to "fit"
export const MAX_ZOOM = 32;

export class ViewTransform {
  constructor() {
    this.scale = 1;
    this.tx = 0;
    this.ty = 0;
    this.fitScale = 1;
    this.fitted = true;
  }

  /** Fit a fw×fh frame into a cw×ch canvas, centred, keeping the aspect ratio. */
  fit(cw, ch, fw, fh) {
    this.fitScale = Math.min(cw / fw, ch / fh) || 1;
    this.scale = this.fitScale;
    this.tx = (cw - fw * this.scale) / 2;
    this.ty = (ch - fh * this.scale) / 2;
    this.fitted = true;
  }

  get zoom() {
    return this.scale / this.fitScale;
  }

  /** Zoom by `factor` keeping the frame point under (cx, cy) fixed. */
  zoomAt(cx, cy, factor) {
    const target = Math.min(MAX_ZOOM, Math.max(MIN_ZOOM, this.zoom * factor)) * this.fitScale;
    const f = target / this.scale;
    this.tx = cx - (cx - this.tx) * f;
    this.ty = cy - (cy - this.ty) * f;
    this.scale = target;
    this.fitted = false;
  }

  pan(dx, dy) {
    this.tx += dx;
    this.ty += dy;
    this.fitted = false;
  }

  /** Keep the view centre when the canvas is resized from (ow, oh) to (cw, ch). */
  resize(ow, oh, cw, ch, fw, fh) {
    if (this.fitted) return this.fit(cw, ch, fw, fh);
    const [x, y] = this.toFrame(ow / 2, oh / 2);
    const zoom = this.zoom;
    this.fitScale = Math.min(cw / fw, ch / fh) || 1;
    this.scale = zoom * this.fitScale;
    this.tx = cw / 2 - x * this.scale;
    this.ty = ch / 2 - y * this.scale;
  }

  toFrame(cx, cy) {
    return [(cx - this.tx) / this.scale, (cy - this.ty) / this.scale];
  }

  toScreen(x, y) {
    return [this.tx + x * this.scale, this.ty + y * this.scale];
  }
}

export function dist(ax, ay, bx, by) {
  return Math.hypot(ax - bx, ay - by);
}
