// @ts-check
// Event log with severity and text filters (events from GET /api/events, then the stream).

const MAX = 1000;

export class EventLog {
  constructor(list) {
    this.list = list;
    this.events = [];
    this.lastId = 0;
    this.severities = new Set(["info", "warning", "error"]);
    this.text = "";
    /** @type {NodeListOf<HTMLInputElement>} */
    const boxes = document.querySelectorAll(".sev-filter input");
    boxes.forEach((box) =>
      box.addEventListener("change", () => {
        if (box.checked) this.severities.add(box.dataset.sev);
        else this.severities.delete(box.dataset.sev);
        this.render();
      }));
    const filter = /** @type {HTMLInputElement} */ (document.getElementById("ev-filter"));
    filter.addEventListener("input", () => {
      this.text = filter.value.toLowerCase();
      this.render();
    });
  }

  add(events) {
    let added = false;
    for (const ev of events) {
      if (ev.id !== undefined && ev.id <= this.lastId) continue;
      this.lastId = Math.max(this.lastId, ev.id ?? 0);
      this.events.push(ev);
      added = true;
    }
    if (this.events.length > MAX) this.events.splice(0, this.events.length - MAX);
    if (added) this.render();
  }

  visible(ev) {
    if (!this.severities.has(ev.severity)) return false;
    if (!this.text) return true;
    return `${ev.kind} ${ev.message} ${ev.client || ""}`.toLowerCase().includes(this.text);
  }

  render() {
    const atBottom = this.list.scrollHeight - this.list.scrollTop - this.list.clientHeight < 30;
    const frag = document.createDocumentFragment();
    for (const ev of this.events.filter((e) => this.visible(e)).slice(-300)) {
      const li = document.createElement("li");
      li.dataset.severity = ev.severity;
      li.dataset.kind = ev.kind;
      const time = document.createElement("time");
      const d = new Date(ev.t * 1000);
      time.dateTime = d.toISOString();
      time.textContent = d.toLocaleTimeString();
      const sev = document.createElement("span");
      sev.className = `sev sev-${ev.severity}`;
      sev.textContent = ev.severity;
      li.append(time, sev, `${ev.kind}: ${ev.message}`);
      frag.append(li);
    }
    this.list.replaceChildren(frag);
    if (atBottom) this.list.scrollTop = this.list.scrollHeight;
  }
}
