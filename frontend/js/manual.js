// @ts-check
// Manual drive (README "Manual drive"): hold WASD or the arrow keys, push the gamepad's left
// stick, or drag the on-screen pad; release to stop.  While a command is held it is sent to
// POST /api/manual every REFRESH_MS; the server's deadman zeroes the coils when refreshes stop
// (TTL 0.1 s), and letting go, losing focus, the link or control sends a stop at once.
// "Assisted" (on by default) sends each command through the navigator's collision veto.
// The gamepad's GAMEPAD_ESTOP button is the E-STOP, for everyone, with or without control.

import { get, post } from "./api.js";
import { estop } from "./controls.js";
import { $ } from "./dom.js";
import { isTextEntry } from "./keys.js";
import { toast } from "./toast.js";

export const REFRESH_MS = 40; // well inside the server's 100 ms TTL
// A control request takes 100-300 ms on a loaded server: a few refreshes in flight keep the
// command fresh (they are idempotent; a stop goes out again after each one that was in flight).
export const MAX_IN_FLIGHT = 3;
export const GAMEPAD_ESTOP = 1; // the right face button (B / ○) of the standard mapping
const STICK_DEADZONE = 0.15;
const PAD_DEADZONE = 0.08;
// image axes: x right, y down (heading 0 = +x, π/2 = +y)
const KEYS = {
  w: [0, -1], arrowup: [0, -1], s: [0, 1], arrowdown: [0, 1],
  a: [-1, 0], arrowleft: [-1, 0], d: [1, 0], arrowright: [1, 0],
};

/** Heading [rad] and speed 0..1 of a stick or pad deflection (x right, y down, |v| ≤ 1), or
 *  null inside the dead zone; the speed grows from 0 at its edge to 1 at full deflection. */
export function vectorCommand(x, y, deadzone = STICK_DEADZONE) {
  const r = Math.hypot(x, y);
  if (!Number.isFinite(r) || r <= deadzone) return null;
  return { heading: Math.atan2(y, x), speed: Math.min(1, (r - deadzone) / (1 - deadzone)) };
}

/** The command of the held drive keys (names as KEYS), or null when none or they cancel. */
export function keysCommand(held) {
  let x = 0;
  let y = 0;
  for (const k of held) {
    const v = KEYS[k];
    if (v) {
      x += v[0];
      y += v[1];
    }
  }
  return x === 0 && y === 0 ? null : { heading: Math.atan2(y, x), speed: 1 };
}

export function driveKey(e) {
  const key = e.key?.toLowerCase();
  return key in KEYS && !e.ctrlKey && !e.metaKey && !e.altKey ? key : null;
}

export class ManualDrive {
  constructor(store) {
    this.store = store;
    this.keys = new Set();
    this.pad = null; // {x, y} in −1..1 while the on-screen pad is held
    this.stick = null;
    this.driving = false; // the last thing sent was a drive command (not a stop)
    this.inFlight = 0;
    this.releasedAt = null; // when the operator last let go [epoch ms] (for the browser tests)
    this.lastError = "";
    this.estopHeld = false;
    this.runId = undefined; // the server run id the manual state was last synced for
    this.sent = 0;
    this.seq = Date.now() * 1000; // increasing across reloads: the server drops late arrivals
    this.bind();
    setInterval(() => this.tick(), REFRESH_MS);
  }

  /** A manual run of ours is running, we hold control, the link is up, no E-stop. */
  active(s = this.store.get()) {
    const server = s.server || {};
    return Boolean(s.canControl && s.manualRun != null && server.run_id === s.manualRun
      && server.state === "running" && !server.estop);
  }

  /** The key is a drive key this module takes (main.js leaves it alone then). */
  handlesKey(e) {
    return Boolean(driveKey(e)) && this.active() && !isTextEntry(e.target)
      && !e.target?.closest?.("dialog");
  }

  command() {
    const cmd = (this.pad && vectorCommand(this.pad.x, this.pad.y, PAD_DEADZONE))
      || (this.stick && vectorCommand(this.stick.x, this.stick.y)) || keysCommand(this.keys);
    if (!cmd) return null;
    const scale = Number($("manual-speed").value) || 1;
    return { heading: cmd.heading, speed: Math.min(1, Math.max(0, cmd.speed * scale)) };
  }

  tick() {
    this.pollGamepad();
    this.update();
  }

  /** Send the held command (at most one request in flight), or a stop when let go. */
  update() {
    const cmd = this.active() ? this.command() : null;
    if (cmd) this.send(cmd);
    else if (this.driving) this.stop();
    this.renderDrive(cmd);
  }

  async send(cmd) {
    if (this.inFlight >= MAX_IN_FLIGHT) return;
    this.inFlight += 1;
    this.driving = true;
    try {
      await post("/api/manual", { ...cmd, assist: $("manual-assist").checked, seq: this.seq++ });
      this.sent += 1;
      this.lastError = "";
    } catch (err) {
      this.refused(err);
    } finally {
      this.inFlight -= 1;
      if (!this.driving) this.stop(); // let go while this refresh was in flight: stop after it
    }
  }

  stop() {
    if (this.driving) this.releasedAt = Date.now();
    this.driving = false;
    post("/api/manual", { heading: 0, speed: 0, seq: this.seq++ }).catch(() => {});
  }

  refused(err) {
    const why = err.detail || err.message;
    if (why !== this.lastError) toast(`Manual drive refused: ${why}`);
    this.lastError = why;
    this.driving = false;
    this.store.refresh?.();
  }

  /** Focus went elsewhere (another window, a text field, a hidden tab): let go of everything. */
  releaseAll() {
    this.keys.clear();
    this.pad = null;
    this.renderKnob(0, 0);
    this.update();
  }

  pollGamepad() {
    const pads = typeof navigator.getGamepads === "function" ? navigator.getGamepads() : [];
    const pad = [...(pads || [])].find((p) => p && p.connected !== false);
    const pressed = Boolean(pad?.buttons?.[GAMEPAD_ESTOP]?.pressed);
    if (pressed && !this.estopHeld) estop(this.store);
    this.estopHeld = pressed;
    this.stick = pad ? { x: Number(pad.axes?.[0]) || 0, y: Number(pad.axes?.[1]) || 0 } : null;
    $("manual-gamepad").textContent = pad ? `gamepad: ${pad.id || "connected"}` : "no gamepad";
  }

  async startRun() {
    try {
      const res = await post("/api/runs", { kind: "manual" });
      this.store.set({ manualRun: res.run_id });
      toast(`Manual run ${res.run_id}: hold WASD or the arrows to drive`, "info", 3000);
    } catch (err) {
      toast(`Manual run rejected: ${err.detail || err.message}`);
    }
    this.store.refresh?.();
  }

  /** Which run (if any) is manual, asked of the server whenever the run changes. */
  async sync(runId) {
    this.runId = runId;
    if (runId == null) {
      this.store.set({ manualRun: null });
      return;
    }
    try {
      const m = await get("/api/manual");
      if (this.runId === runId) this.store.set({ manualRun: m.run_id });
    } catch {
      /* retried on the next run change or reconnect */
    }
  }

  bind() {
    document.addEventListener("keydown", (e) => {
      if (!this.handlesKey(e)) return;
      e.preventDefault();
      if (!e.repeat) {
        this.keys.add(driveKey(e));
        this.update();
      }
    });
    document.addEventListener("keyup", (e) => {
      const key = driveKey({ key: e.key }); // a modifier pressed meanwhile still releases it
      if (key && this.keys.delete(key)) this.update();
    });
    window.addEventListener("blur", () => this.releaseAll());
    document.addEventListener("visibilitychange", () => document.hidden && this.releaseAll());
    document.addEventListener("focusin", (e) => isTextEntry(e.target) && this.releaseAll());
    $("manual-start").addEventListener("click", () => this.startRun());
    $("manual-speed").addEventListener("input", () => {
      $("manual-speed-value").textContent = `${Math.round(Number($("manual-speed").value) * 100)}%`;
    });
    this.bindPad($("manual-pad"));
  }

  bindPad(pad) {
    const at = (e) => {
      const box = pad.getBoundingClientRect();
      const r = box.width / 2;
      let x = (e.clientX - box.left - r) / r;
      let y = (e.clientY - box.top - r) / r;
      const len = Math.hypot(x, y);
      if (len > 1) {
        x /= len;
        y /= len;
      }
      this.pad = { x, y };
      this.renderKnob(x, y);
      this.update();
    };
    const release = () => {
      if (!this.pad) return;
      this.pad = null;
      this.renderKnob(0, 0);
      this.update();
    };
    pad.addEventListener("pointerdown", (e) => {
      if (!this.active()) return;
      e.preventDefault();
      pad.setPointerCapture?.(e.pointerId);
      at(e);
    });
    pad.addEventListener("pointermove", (e) => this.pad && at(e));
    for (const name of ["pointerup", "pointercancel", "lostpointercapture"]) {
      pad.addEventListener(name, release);
    }
  }

  renderKnob(x, y) {
    $("manual-knob").style.transform = `translate(${(x * 75).toFixed(1)}%, ${(y * 75).toFixed(1)}%)`;
  }

  renderDrive(cmd) {
    const assisted = $("manual-assist").checked ? ", assisted" : "";
    const text = !this.active() ? "" : cmd
      ? `driving ${Math.round((cmd.heading * 180) / Math.PI)}° at ${Math.round(cmd.speed * 100)}%${assisted}`
      : "hold WASD / arrows, the stick or the pad";
    const el = $("manual-status");
    if (text && el.textContent !== text) el.textContent = text;
    $("manual-pad").dataset.driving = String(Boolean(cmd));
  }

  /** The panel: Start while idle with control; the pad live only in our manual run. */
  render(s) {
    const server = s.server || {};
    if (server.run_id !== this.runId) this.sync(server.run_id ?? null);
    const idle = !["running", "paused", "stopping"].includes(server.state);
    $("manual-start").disabled = !s.canControl || !idle || Boolean(server.estop);
    const on = this.active(s);
    $("manual-pad").dataset.active = String(on);
    $("manual-pad").setAttribute("aria-disabled", String(!on));
    $("manual-speed").disabled = !s.canControl;
    $("manual-assist").disabled = !s.canControl;
    const status = on ? null : server.estop ? "E-stop latched"
      : s.manualRun != null && server.run_id === s.manualRun ? `manual run ${s.manualRun} ${server.state}`
        : !s.canControl ? "take control to drive" : "no manual run";
    if (status) $("manual-status").textContent = status;
    if (!on && this.driving) this.update(); // lost control, the link or the run: stop now
  }
}
