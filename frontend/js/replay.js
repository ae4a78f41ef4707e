// @ts-check
// Run replay as an image sequence: the run's archived stream JPEGs
// (GET /api/runs/ID/frames/SEQ.jpg, nearest frame at or before SEQ) played on the telemetry
// timeline (row i: seq, run time rel[i] [s]).  Play/pause, speed, a scrubber over telemetry
// rows; `onPosition(i)` moves the plot cursors and the "at this frame" values, `onFrame(seq)`
// follows each picture shown (the overlays are drawn for its seq).  One frame
// request in flight at a time and the newest wanted frame wins, so playback at 8× skips frames
// instead of queueing them.

export const SPEEDS = [0.25, 0.5, 1, 2, 4, 8];

/** Largest i with sorted[i] <= value (0 when value precedes every element). */
export function indexAtOrBefore(sorted, value) {
  let lo = 0;
  let hi = sorted.length - 1;
  if (hi < 0) return -1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (sorted[mid] <= value) lo = mid;
    else hi = mid - 1;
  }
  return lo;
}

/** The archived seq to ask for at telemetry seq `seq`, or null when there is no archive. */
export function frameSeqFor(seq, manifest) {
  if (!manifest || !manifest.count) return null;
  return Math.min(manifest.last_seq, Math.max(manifest.first_seq, seq));
}

/**
 * The replay's controls (runs.js makes them).
 * @typedef {{ img: HTMLImageElement, play: HTMLButtonElement, speed: HTMLSelectElement,
 *   scrub: HTMLInputElement, time: HTMLElement }} ReplayElements
 */

export class Replay {
  /**
   * els: { img, play, speed, scrub, time }; seqs/rel: telemetry rows (seq, run time [s]);
   * manifest: GET /api/runs/ID/frames (or null); onPosition(i) after every move, onFrame(seq)
   * once the picture of archived frame `seq` is shown.
   */
  constructor({ runId, seqs, rel, manifest, els, onPosition, onFrame }) {
    this.runId = runId;
    /** @type {number[]} */
    this.seqs = seqs;
    /** @type {number[]} */
    this.rel = rel;
    this.manifest = manifest;
    /** @type {ReplayElements} */
    this.els = els;
    /** @type {((i: number) => void) | undefined} */
    this.onPosition = onPosition;
    /** @type {((seq: number) => void) | undefined} */
    this.onFrame = onFrame;
    this.idx = -1;
    this.t = 0;
    this.speed = 1;
    this.playing = false;
    this.want = null;
    this.shown = null;
    this.inflight = false;
    this.url = null;
    this.raf = 0;
    this.bind();
    if (seqs.length) this.seekIndex(0);
  }

  bind() {
    const { play, speed, scrub } = this.els;
    play.addEventListener("click", () => this.toggle());
    speed.addEventListener("change", () => (this.speed = Number(speed.value)));
    scrub.addEventListener("input", () => {
      this.pause();
      this.seekIndex(Number(scrub.value));
    });
  }

  toggle() {
    if (this.playing) this.pause();
    else this.play();
  }

  play() {
    if (!this.seqs.length) return;
    if (this.idx >= this.seqs.length - 1) this.seekIndex(0); // replay from the start
    this.playing = true;
    this.last = performance.now();
    this.renderButton();
    this.raf = requestAnimationFrame((now) => this.tick(now));
  }

  pause() {
    this.playing = false;
    cancelAnimationFrame(this.raf);
    this.renderButton();
  }

  renderButton() {
    const b = this.els.play;
    b.textContent = this.playing ? "❚❚ Pause" : "▶ Play";
    b.setAttribute("aria-label", this.playing ? "Pause replay" : "Play replay");
    b.setAttribute("aria-pressed", String(this.playing));
  }

  tick(now) {
    if (!this.playing) return;
    this.t += ((now - this.last) / 1000) * this.speed;
    this.last = now;
    const end = this.seqs.length - 1;
    const idx = Math.min(end, indexAtOrBefore(this.rel, this.t));
    if (idx !== this.idx) this.show(idx);
    if (idx >= end) {
      this.pause();
      return;
    }
    this.raf = requestAnimationFrame((n) => this.tick(n));
  }

  /** Jump to telemetry row `idx` (scrubber, plot click). */
  seekIndex(idx) {
    idx = Math.max(0, Math.min(this.seqs.length - 1, Math.round(idx)));
    this.t = this.rel[idx];
    this.show(idx);
  }

  /**
   * Jump to run time `t` [s]: the last row at or before it, or with `after` the first row at
   * or after it (an event marker: an event is logged after the frame that caused it, so the
   * next row is the first to show its effect).
   */
  seekTime(t, { after = false } = {}) {
    const i = Math.max(0, indexAtOrBefore(this.rel, t));
    this.seekIndex(after && this.rel[i] < t ? i + 1 : i);
  }

  show(idx) {
    this.idx = idx;
    const { scrub, time } = this.els;
    scrub.value = String(idx);
    scrub.setAttribute("aria-valuetext", `${this.rel[idx].toFixed(2)} s, frame ${this.seqs[idx]}`);
    const total = this.rel[this.rel.length - 1] || 0;
    time.textContent = `${this.rel[idx].toFixed(2)} / ${total.toFixed(2)} s · frame ${this.seqs[idx]}`;
    this.onPosition?.(idx);
    this.request(frameSeqFor(this.seqs[idx], this.manifest));
  }

  request(seq) {
    if (seq === null) return;
    this.want = seq;
    if (!this.inflight) this.fetchLoop();
  }

  async fetchLoop() {
    this.inflight = true;
    try {
      while (this.want !== null && this.want !== this.shown) {
        const seq = this.want;
        await this.load(seq);
        this.shown = seq;
      }
    } finally {
      this.inflight = false;
    }
  }

  async load(seq) {
    const { img } = this.els;
    let res;
    try {
      res = await fetch(`/api/runs/${this.runId}/frames/${seq}.jpg`);
    } catch {
      return; // server away: the next move retries
    }
    if (!res.ok) {
      img.dataset.error = `frame ${seq}: HTTP ${res.status}`;
      return;
    }
    const blob = await res.blob();
    if (this.dead) return;
    const url = URL.createObjectURL(blob);
    img.src = url;
    try {
      await img.decode();
    } catch {
      /* a damaged frame: keep going */
    }
    if (this.url) URL.revokeObjectURL(this.url);
    this.url = url;
    img.dataset.seq = res.headers.get("X-Frame-Seq") || String(seq);
    delete img.dataset.error;
    this.onFrame?.(Number(img.dataset.seq));
  }

  destroy() {
    this.dead = true;
    this.pause();
    this.want = null;
    if (this.url) URL.revokeObjectURL(this.url);
  }
}
