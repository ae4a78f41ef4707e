// @ts-check
// Recording on demand (README "Camera"): Record clip toggles a recording of the stream
// (POST /api/clips, /api/clips/stop), Snapshot keeps the newest frame at full size with its
// telemetry (POST /api/snapshots) and downloads the view as the operator sees it (overlay
// included); the runs page lists the clips and plays the one picked (GET /api/clips).

import { get, post } from "./api.js";
import { $, esc } from "./dom.js";
import { toast } from "./toast.js";

const POLL_MS = 5000;

/** Save a blob under a file name (the browser's download). */
function download(blob, name) {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = name;
  a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 10_000);
}

export class Recorder {
  constructor(view) {
    this.view = view;
    this.recording = null;
    this.fault = null; // the last recording fault shown (each is shown once)
    $("clip-record").addEventListener("click", () => this.toggle());
    $("rec-badge").addEventListener("click", () => this.recording != null && this.toggle());
    $("snapshot").addEventListener("click", () => this.snapshot());
    this.poll();
    setInterval(() => this.poll(), POLL_MS); // a clip another page started shows here too
  }

  async poll() {
    try {
      this.show(await get("/api/clips"));
    } catch {
      /* the link: the status bar says so */
    }
  }

  async toggle() {
    try {
      this.show(await post(this.recording == null ? "/api/clips" : "/api/clips/stop"));
    } catch (err) {
      toast(`Recording refused: ${err.detail || err.message}`);
    }
  }

  show(clips) {
    this.recording = clips.recording;
    const b = $("clip-record");
    b.setAttribute("aria-pressed", String(clips.recording != null));
    b.textContent = clips.recording != null ? `■ Stop clip ${clips.recording}` : "● Record clip";
    $("rec-badge").hidden = clips.recording == null;
    $("rec-badge").textContent = `● REC clip ${clips.recording}`;
    if (clips.fault && clips.fault !== this.fault) toast(`Clip recording: ${clips.fault}`);
    this.fault = clips.fault;
  }

  async snapshot() {
    try {
      const snap = await post("/api/snapshots");
      this.view.draw();
      this.view.canvas.toBlob((blob) => blob && download(blob, `${snap.stem}_view.png`));
      toast(`Snapshot ${snap.stem}: the frame and its telemetry are kept on the server`, "info", 4000);
      $("snapshot").dataset.stem = snap.stem;
    } catch (err) {
      toast(`Snapshot failed: ${err.detail || err.message}`);
    }
  }
}

/** The runs page's clip list; picking one plays it below the list. */
export async function renderClips() {
  let clips;
  try {
    clips = await get("/api/clips");
  } catch {
    return; // the runs list says what is wrong with the link
  }
  const list = $("clips-list");
  list.innerHTML = clips.files.length ? clips.files.map((f) => `<li><a href="${esc(f.url)}"
      data-clip="${esc(f.name)}">${esc(f.name)}</a> ${esc((f.bytes / 1e6).toFixed(1))} MB
      <a class="download" href="${esc(f.url)}" download="${esc(f.name)}">download</a></li>`).join("")
    : '<li class="muted">No clip yet.</li>';
  for (const a of /** @type {NodeListOf<HTMLAnchorElement>} */ (list.querySelectorAll("a[data-clip]"))) {
    a.addEventListener("click", (e) => {
      e.preventDefault();
      const video = /** @type {HTMLVideoElement} */ ($("clip-video"));
      video.hidden = false;
      video.src = a.href;
      video.play().catch(() => {}); // a browser may want a gesture first: the controls are there
    });
  }
}
