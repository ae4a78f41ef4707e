// @ts-check
// Opt-in browser notifications for remote monitoring of long trials: run finished, robot lost,
// E-stop and link lost.  Off until the operator clicks Alerts; the permission is asked for
// only in that click.  The choice is kept per browser (localStorage).

import { outcomeText } from "./progress.js";
import { toast } from "./toast.js";

const KEY = "parkour.notify";

/** The notification (title, body, tag) an event deserves, or null. Pure. */
export function noteForEvent(ev) {
  if (ev.kind === "robot_lost") {
    return { title: "Robot lost", body: ev.message || "the robot was lost", tag: `robot-lost-${ev.run_id}` };
  }
  if (ev.kind === "estop") {
    return { title: "E-STOP", body: ev.message || "E-stop latched: coils at zero", tag: "estop" };
  }
  return null;
}

export function noteForRun(run) {
  const word = { success: "finished", abort: "aborted", fail: "failed" }[run.status] || "ended";
  return { title: `Run ${run.id} ${word}`, body: outcomeText(run), tag: `run-${run.id}` };
}

export function noteForLinkLost(lastSeenText) {
  return { title: "Link to the rig lost", body: `Nothing on the dashboard is live. ${lastSeenText}`,
    tag: "link-lost" };
}

export class Notifier {
  constructor(button) {
    this.button = button;
    this.sent = [];
    this.api = typeof window.Notification === "function" ? window.Notification : null;
    this.enabled = Boolean(this.api) && localStorage.getItem(KEY) === "on"
      && this.api.permission === "granted";
    button.addEventListener("click", () => this.toggle());
    this.render();
  }

  async toggle() {
    if (!this.api) {
      toast("This browser has no notifications", "error", 4000);
      return;
    }
    if (this.enabled) {
      this.enabled = false;
    } else {
      const answer = this.api.permission === "granted" ? "granted" : await this.api.requestPermission();
      this.enabled = answer === "granted";
      if (!this.enabled) toast("Notifications are blocked for this page in the browser's settings", "error", 6000);
    }
    localStorage.setItem(KEY, this.enabled ? "on" : "off");
    this.render();
    if (this.enabled) toast("Notifications on: run finished, robot lost, E-stop, link lost", "info", 3000);
  }

  render() {
    const b = this.button;
    b.setAttribute("aria-pressed", String(this.enabled));
    b.textContent = this.enabled ? "Alerts on" : "Alerts off";
    b.title = !this.api ? "This browser has no notifications"
      : this.enabled ? "Browser notifications on (run finished, robot lost, E-stop, link lost); click to turn off"
        : "Turn on browser notifications for run finished, robot lost, E-stop and link lost";
  }

  /** Show `note` if the operator opted in (one per tag: a repeat replaces the last). */
  show(note) {
    if (!note || !this.enabled || this.api.permission !== "granted") return;
    this.sent.push(note);
    try {
      const n = new this.api(note.title, { body: note.body, tag: note.tag, requireInteraction: note.tag === "estop" });
      n.onclick = () => window.focus();
    } catch {
      /* e.g. a mobile browser that only notifies through a service worker */
    }
  }
}
