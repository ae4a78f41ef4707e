// @ts-check
// Click modes (R robot, T target, W waypoint, I inflate, X remove): each click becomes one REST
// action, drawn at once as a pending marker and confirmed (or rejected, with the server's
// reason shown at the click) by the answer and the following state message.  A robot click
// waits for the frame that tried it (telemetry `selection`): the tracker can still refuse it.

import { del, post, put } from "./api.js";
import { dist } from "./geometry.js";
import { obstaclesOf } from "./overlay.js";
import { toast } from "./toast.js";

export const MODES = { r: "robot", t: "target", w: "waypoint", i: "inflate", x: "remove" };
const HINTS = {
  robot: "Click the microrobot to select it",
  target: "Click to add the next target",
  waypoint: "Click to add an operator waypoint",
  inflate: "Click an obstacle, then scroll or use the slider to set δ",
  remove: "Click a target, waypoint or inflated obstacle to remove it",
};
const PICK_PX = 14; // screen radius for picking a marker [CSS px]
let nextId = 1;

export class Modes {
  constructor(store, view) {
    this.store = store;
    this.view = view;
    this.deltaTimer = null;
    this.outcomes = new Map(); // robot click → its outcome, when it came before the answer
    this.waiting = new Map(); // robot click → resolves its outcome
  }

  set(mode) {
    this.store.set({ mode, inflatePreview: mode === "inflate" ? this.store.get().inflatePreview : null });
    document.getElementById("view-hint").textContent = HINTS[mode];
  }

  addPending(kind, x, y) {
    const p = { id: nextId++, kind, x, y, status: "pending" };
    this.store.set({ pending: [...this.store.get().pending, p] });
    this.view.dirty = true;
    return p;
  }

  settle(p, err) {
    const drop = () => {
      this.store.set({ pending: this.store.get().pending.filter((q) => q.id !== p.id) });
      this.view.dirty = true;
    };
    if (!err) return drop();
    p.status = "rejected";
    p.reason = err.detail || err.message; // shown at the click (hud.js renderClickNotes)
    this.store.set({ pending: [...this.store.get().pending] });
    toast(`Rejected: ${p.reason}`);
    setTimeout(drop, 4000);
  }

  /** The frame that tried a robot click reported its outcome (telemetry `selection`). */
  selectionOutcome(sel) {
    const key = clickKey(...sel.click);
    const wait = this.waiting.get(key);
    if (wait) wait(sel);
    else this.outcomes.set(key, sel); // before the REST answer: kept for it
    if (this.outcomes.size > 20) this.outcomes.delete(this.outcomes.keys().next().value);
  }

  /** The outcome of the robot click at (x, y) [px]: the tracker takes it on the next frame,
   * after the REST answer; null if none arrives in `ms` (a pipeline that does not say). */
  selection(x, y, ms = 5000) {
    const key = clickKey(x, y);
    const early = this.outcomes.get(key);
    this.outcomes.delete(key);
    if (early) return Promise.resolve(early);
    return new Promise((resolve) => {
      const done = (sel) => {
        this.waiting.delete(key);
        clearTimeout(timer);
        resolve(sel);
      };
      const timer = setTimeout(() => done(null), ms);
      this.waiting.set(key, done);
    });
  }

  async click(x, y) {
    const s = this.store.get();
    if (!s.canControl) {
      toast("Read-only: take control first", "info", 2500);
      return;
    }
    const handler = { robot: this.robot, target: this.point, waypoint: this.point,
      inflate: this.inflate, remove: this.remove }[s.mode];
    await handler.call(this, x, y, s.mode);
  }

  async robot(x, y) {
    const p = this.addPending("robot", x, y);
    const [cx, cy] = [round(x), round(y)];
    this.outcomes.delete(clickKey(cx, cy));
    try {
      const res = await post("/api/robot", { x: cx, y: cy });
      const sel = await this.selection(cx, cy);
      if (sel?.error) throw new Error(sel.error); // the tracker found no robot there
      this.applyServer({ robot: res.robot });
      this.settle(p);
    } catch (err) {
      this.settle(p, err);
    }
  }

  async point(x, y, kind) {
    const name = `${kind}s`;
    const p = this.addPending(kind, x, y);
    try {
      const res = await post(`/api/${name}`, { x: round(x), y: round(y) });
      this.applyServer({ [name]: res[name] });
      this.settle(p);
    } catch (err) {
      this.settle(p, err);
    }
  }

  async inflate(x, y) {
    const s = this.store.get();
    const R = s.server?.params?.robot_radius ?? 0;
    const obstacles = obstaclesOf(s.telemetry);
    if (!obstacles.length) {
      toast("The server reports no obstacle positions in telemetry", "info", 3000);
      return;
    }
    let best = null;
    for (const o of obstacles) {
      const d = dist(x, y, o.x, o.y) - (o.r + R + (s.server?.inflation?.[o.id] || 0));
      if (!best || d < best.d) best = { o, d };
    }
    if (best.d > PICK_PX / this.view.t.scale) {
      toast("No obstacle there: click inside a cell", "info", 2500);
      return;
    }
    const delta = s.server?.inflation?.[String(best.o.id)] || 0;
    this.store.set({ inflatePreview: { id: best.o.id, delta, pending: false } });
    /** @type {HTMLInputElement} */ (document.getElementById("inflate-delta")).value = String(delta);
    this.view.dirty = true;
  }

  /** Change δ of the selected obstacle (slider or wheel); sent after a short pause. */
  setDelta(delta) {
    const prev = this.store.get().inflatePreview;
    if (!prev) return;
    delta = Math.max(0, Math.min(1000, Math.round(delta)));
    this.store.set({ inflatePreview: { ...prev, delta, pending: true } });
    this.view.dirty = true;
    clearTimeout(this.deltaTimer);
    this.deltaTimer = setTimeout(() => this.sendDelta(prev.id, delta), 250);
  }

  async sendDelta(id, delta) {
    try {
      await put(`/api/obstacles/${id}/inflation`, { delta });
      const server = this.store.get().server || {};
      this.applyServer({ inflation: { ...(server.inflation || {}), [String(id)]: delta } });
      const cur = this.store.get().inflatePreview;
      if (cur && cur.id === id) this.store.set({ inflatePreview: { ...cur, pending: false } });
    } catch (err) {
      toast(`Inflation rejected: ${err.detail || err.message}`);
      this.store.set({ inflatePreview: null });
    }
    this.view.dirty = true;
  }

  async remove(x, y) {
    const s = this.store.get();
    const server = s.server || {};
    const pick = this.pick(x, y, server);
    if (!pick) {
      toast("Nothing to remove there", "info", 2000);
      return;
    }
    try {
      if (pick.kind === "obstacle") {
        await put(`/api/obstacles/${pick.id}/inflation`, { delta: 0 });
        this.applyServer({ inflation: { ...(server.inflation || {}), [String(pick.id)]: 0 } });
      } else {
        const res = await del(`/api/${pick.kind}/${pick.index}`);
        this.applyServer({ [pick.kind]: res[pick.kind] });
      }
    } catch (err) {
      toast(`Remove rejected: ${err.detail || err.message}`);
    }
  }

  pick(x, y, server) {
    const tol = PICK_PX / this.view.t.scale;
    for (const kind of ["targets", "waypoints"]) {
      const idx = (server[kind] || []).findIndex(([px, py]) => dist(x, y, px, py) <= tol);
      if (idx >= 0) return { kind, index: idx };
    }
    const R = server.params?.robot_radius ?? 0;
    for (const o of obstaclesOf(this.store.get().telemetry)) {
      const delta = server.inflation?.[String(o.id)] || 0;
      if (delta > 0 && dist(x, y, o.x, o.y) <= o.r + R + delta) return { kind: "obstacle", id: o.id };
    }
    return null;
  }

  applyServer(patch) {
    this.store.set({ server: { ...(this.store.get().server || {}), ...patch } });
    this.view.dirty = true;
  }
}

const round = (v) => Math.round(v * 100) / 100;
const clickKey = (x, y) => `${round(x)},${round(y)}`;
