// @ts-check
// Runs page (#/runs, #/runs/ID): history (status, outcome reason, controller, targets, note and
// tags; filters), run details with an editable note and tags, telemetry plots, CSV and
// video-segment downloads, and the replay: the run's archived stream frames played as an image
// sequence in sync with the telemetry (plot cursors and the values at the current frame follow
// it; a click on a plot seeks), with the operator's overlays drawn over each frame
// (replay_overlay.js) and the run's events marked on the timeline and the plots.  The mp4v
// segments stay downloadable; Chromium cannot play mp4v.

import { ApiError, clientId, get } from "./api.js";
import { makeChart } from "./charts.js";
import { num, parseCsv } from "./csv.js";
import { renderClips } from "./clips.js";
import { $, esc } from "./dom.js";
import { Replay, SPEEDS } from "./replay.js";
import { ReplayOverlay, stackRows, timelineMarks } from "./replay_overlay.js";
import { bindNotes, notesForm, tagChips } from "./run_notes.js";
import { toast } from "./toast.js";

const CONTROLLERS = { none: "AGP only", rule: "AGP + rule", rl: "AGP + RL" };
const MARK_ROW_PX = 21; // one row of timeline marks [CSS px]

/** run-000012_2026-12-17T16-03Z: the id and the start [UTC, minutes], as the server names files. */
export function runStem(runId, startedAt) {
  const iso = new Date(startedAt * 1000).toISOString(); // 2026-12-17T16:03:12.345Z
  return `run-${String(runId).padStart(6, "0")}_${iso.slice(0, 13)}-${iso.slice(14, 16)}Z`;
}

/** The CSV's download name (the server's Content-Disposition gives the same). */
export const csvName = (run) => `${runStem(run.id, run.started_at)}_telemetry.csv`;

/** A segment's download name: the manifest's, else run-000012.mp4 / run-000012_part-02.mp4. */
export function segmentName(runId, seg, nSegments = 1) {
  if (seg.filename) return seg.filename;
  const ext = String(seg.url || "").split(".").pop() || "mp4";
  const part = nSegments > 1 ? `_part-${String(seg.idx + 1).padStart(2, "0")}` : "";
  return `run-${String(runId).padStart(6, "0")}${part}.${ext}`;
}

/** The file name in a Content-Disposition header (null when there is none). */
export function dispositionName(header) {
  const m = /filename\*?=(?:UTF-8'')?"?([^";]+)"?/iu.exec(header || "");
  return m ? decodeURIComponent(m[1]) : null;
}

/**
 * Runs with `status` ("" = any) and `controller` ("" = any) whose reason, note, tags,
 * controller or operator contain `text`; "#tag" matches that tag exactly.
 */
export function filterRuns(runs, status, text, controller = "") {
  const needle = (text || "").trim().toLowerCase();
  const tag = needle.startsWith("#") ? needle.slice(1) : null;
  const hit = (r) => (tag !== null ? (r.tags || []).some((t) => t.toLowerCase() === tag)
    : [r.reason, r.note, r.params?.controller, CONTROLLERS[r.params?.controller], r.operator, ...(r.tags || [])]
      .some((v) => String(v ?? "").toLowerCase().includes(needle)));
  return runs.filter((r) => (!status || r.status === status)
    && (!controller || r.params?.controller === controller) && (!needle || hit(r)));
}

const when = (t) => (t ? new Date(t * 1000).toLocaleString() : "—");
const fmt = (v, d = 0) => (v === null || v === undefined || !Number.isFinite(v) ? "—" : v.toFixed(d));

export class RunsPage {
  constructor(store) {
    this.store = store;
    this.charts = [];
    this.replay = null;
    this.loading = null; // AbortController of the run detail being fetched
    this.runs = [];
    this.selected = null;
    $("runs-refresh").addEventListener("click", () => this.list(this.selected));
    for (const id of ["runs-status", "runs-controller"]) $(id).addEventListener("change", () => this.renderList());
    $("runs-text").addEventListener("input", () => this.renderList());
  }

  async show(runId) {
    await this.list(runId);
    if (runId) await this.detail(runId);
  }

  /** Leaving the page: stop the replay. */
  hide() {
    this.replay?.pause();
  }

  async list(selected) {
    this.selected = selected ?? null;
    try {
      this.runs = await get("/api/runs?limit=200");
    } catch (err) {
      toast(`Runs: ${err.detail}`);
      return;
    }
    this.renderList();
    renderClips();
  }

  renderList() {
    const shown = filterRuns(this.runs, $("runs-status").value, $("runs-text").value,
      $("runs-controller").value);
    $("runs-table").querySelector("tbody").replaceChildren(...shown.map((r) => this.row(r, this.selected)));
    $("runs-count").textContent = shown.length === this.runs.length ? `${shown.length} runs`
      : `${shown.length} of ${this.runs.length} runs`;
  }

  row(r, selected) {
    const tr = document.createElement("tr");
    tr.dataset.runId = r.id;
    tr.dataset.status = r.status;
    tr.tabIndex = 0;
    tr.setAttribute("aria-selected", String(Number(selected) === r.id));
    tr.setAttribute("aria-label", `Run ${r.id}, ${r.status}${r.reason ? `: ${r.reason}` : ""}`);
    const dur = r.ended_at ? `${(r.ended_at - r.started_at).toFixed(1)} s` : "running";
    const pts = (r.targets || []).map(([x, y]) => `(${Math.round(x)}, ${Math.round(y)})`).join(" → ");
    const n = (r.targets || []).length;
    const wp = (r.waypoints || []).length;
    tr.innerHTML = `<td>${esc(r.id)}</td><td>${esc(when(r.started_at))}</td><td>${esc(dur)}</td>`
      + `<td class="status-${esc(r.status)}">${esc(r.status)}</td>`
      + `<td class="clip" data-col="reason" title="${esc(r.reason)}">${esc(r.reason ?? "")}</td>`
      + `<td data-col="controller">${esc(CONTROLLERS[r.params?.controller] ?? r.params?.controller)}</td>`
      + `<td data-col="targets" title="${esc(pts || "none")}">${esc(n)}${wp ? ` <span class="muted">+${esc(wp)} wp</span>` : ""}</td>`
      + `<td class="clip" data-col="note" title="${esc([r.note, ...(r.tags || []).map((t) => `#${t}`)].filter(Boolean).join(" "))}">`
      + `${esc(r.note ?? "")}${r.tags?.length ? ` <span class="tags" data-col="tags">${tagChips(r.tags)}</span>` : ""}</td>`
      + `<td>${esc(r.n_frames)}</td>`;
    const open = () => (location.hash = `#/runs/${r.id}`);
    tr.addEventListener("click", open);
    tr.addEventListener("keydown", (e) => e.key === "Enter" && open());
    return tr;
  }

  /** Show one run; a newer selection aborts this one's requests, and a late answer is dropped. */
  async detail(runId) {
    const box = $("run-detail");
    this.loading?.abort();
    const loading = new AbortController();
    this.loading = loading;
    const signal = loading.signal;
    box.dataset.runId = String(runId);
    let run, csv, events, video, frames;
    try {
      [run, csv, events, video, frames] = await Promise.all([
        get(`/api/runs/${runId}`, { signal }),
        fetchCsv(runId, signal).then((r) => r.text),
        get(`/api/runs/${runId}/events`, { signal }),
        get(`/api/runs/${runId}/video`, { signal }),
        get(`/api/runs/${runId}/frames`, { signal })
          .catch((err) => (err instanceof ApiError ? err : Promise.reject(err))),
      ]);
    } catch (err) {
      if (this.loading !== loading) return; // a newer run was selected meanwhile
      box.innerHTML = `<p class="muted">Run ${esc(runId)}: ${esc(err.detail || err.message)}</p>`;
      box.dataset.shown = String(runId);
      return;
    }
    if (this.loading !== loading) return;
    this.replay?.destroy();
    this.replay = null;
    this.overlay?.destroy();
    this.overlay = null;
    for (const c of this.charts) {
      c.disconnect();
      c.destroy();
    }
    this.charts = [];
    this.rows = parseCsv(csv);
    const geometry = await this.geometry();
    if (this.loading !== loading) return;
    this.um = geometry.um;
    const archive = frames instanceof ApiError ? null : frames;
    box.innerHTML = this.template(run, events, video, archive, frames);
    this.series();
    this.marks = timelineMarks(events, this.times[0] ?? run.started_at, this.rel.at(-1) ?? 0);
    this.plot(box.querySelector(".run-plots"));
    this.setupReplay(run, archive, events, geometry.frameSize);
    this.renderMarks();
    bindNotes(run, (id, saved) => this.noteSaved(id, saved));
    $("csv-download").addEventListener("click", (e) => {
      e.preventDefault();
      downloadCsv(run);
    });
    box.dataset.shown = String(run.id);
  }

  template(run, events, video, archive, framesAnswer) {
    const shown = (v) => (v && typeof v === "object" // a group, e.g. the run's segmentation
      ? Object.entries(v).map(([k, x]) => `${k} ${x}`).join(", ") : v);
    const params = Object.entries(run.params || {})
      .map(([k, v]) => `<dt>${esc(k)}</dt><dd>${esc(shown(v))}</dd>`).join("");
    const pts = (p) => (p || []).map(([x, y]) => `(${Math.round(x)}, ${Math.round(y)})`).join(" → ");
    const evs = events.slice(-200).map((e) => `<li data-severity="${esc(e.severity)}">`
      + `<span class="sev sev-${esc(e.severity)}">${esc(e.severity)}</span>${esc(e.kind)}: ${esc(e.message)}</li>`).join("");
    // the first segment a browser plays (H.264 or WebM; runs recorded as mp4v only download)
    const playable = video.segments.find((s) => s.n_frames > 0 && s.plays_in_browser);
    const segs = video.segments.filter((s) => s.n_frames > 0).map((s) => `<li><a class="download"
        href="${esc(s.url)}" download="${esc(segmentName(run.id, s, video.segments.length))}">Segment ${esc(s.idx + 1)}</a> frames ${esc(s.first_seq)}–${esc(s.last_seq)}
        (${esc(s.n_frames)}, ${esc(s.width)}×${esc(s.height)} px, ${esc(s.url.split(".").pop())})</li>`).join("");
    const n = Math.max(0, this.rows.length - 1);
    const noFrames = archive && archive.count ? ""
      : `<p class="muted" id="replay-missing">No replay frames: ${esc(archive ? "the archive is empty" : framesAnswer.detail)}.</p>`;
    return `<h2>Run ${esc(run.id)} <span class="status-${esc(run.status)}">${esc(run.status)}</span>
        <span class="tags" id="run-tags-shown">${tagChips(run.tags)}</span></h2>
      <div class="run-detail-grid">
        <div>
          ${notesForm(run)}
          <dl class="kv"><dt>Exit</dt><dd>${esc(run.status)}: ${esc(run.reason)}</dd>
            <dt>Started</dt><dd>${esc(when(run.started_at))}</dd><dt>Ended</dt><dd>${esc(when(run.ended_at))}</dd>
            <dt>Operator</dt><dd>${esc(run.operator)}</dd><dt>Software</dt><dd>${esc(run.software_version)}</dd>
            <dt>Frames</dt><dd>${esc(run.n_telemetry)}${archive?.count ? ` telemetry rows, ${archive.count} archived images` : ""}</dd>
            <dt>Targets</dt><dd>${esc(pts(run.targets))}</dd><dt>Waypoints</dt><dd>${esc(pts(run.waypoints) || "none")}</dd>
            ${params}</dl>
          <a class="download" id="csv-download" href="/api/runs/${esc(run.id)}/telemetry.csv"
             download="${esc(csvName(run))}">Download telemetry CSV</a>
          <h3>Video</h3>
          ${playable ? `<video id="run-video" class="run-video" controls preload="metadata"
              src="${esc(playable.url)}" aria-label="Video of run ${esc(run.id)}, segment ${esc(playable.idx + 1)}"></video>` : ""}
          ${segs ? `<ul class="segments" id="video-segments">${segs}</ul>`
            : '<p class="muted">No video segment written (yet).</p>'}
        </div>
        <section class="replay" aria-label="Replay of run ${esc(run.id)}">
          <div class="replay-frame">
            <img id="replay-img" alt="Recorded frame of run ${esc(run.id)} at the replay position">
            <canvas id="replay-overlay" class="replay-overlay" role="img"
              aria-label="The operator's overlays at the replay position"></canvas>
            ${noFrames}
          </div>
          <p class="muted replay-legend" id="replay-legend" aria-live="off"></p>
          <div class="replay-controls" role="group" aria-label="Replay controls">
            <button type="button" id="replay-play" aria-pressed="false" aria-label="Play replay">▶ Play</button>
            <label for="replay-speed" class="sr-only">Replay speed</label>
            <select id="replay-speed" title="Replay speed">
              ${SPEEDS.map((s) => `<option value="${s}"${s === 1 ? " selected" : ""}>${s}×</option>`).join("")}
            </select>
            <div class="replay-track">
              <input type="range" id="replay-scrub" min="0" max="${esc(n)}" value="0" step="1"
                     aria-label="Replay position (telemetry row)">
              <div class="replay-marks" id="replay-marks" role="group" aria-label="Events on the replay timeline"></div>
            </div>
          </div>
          <p class="muted replay-time" id="replay-time" aria-live="off">—</p>
          <dl class="kv replay-now" id="replay-now" aria-label="Telemetry at the replay position"></dl>
        </section>
      </div>
      <div class="run-plots"></div>
      <h2>Events</h2><ol class="event-log run-events">${evs}</ol>`;
  }

  series() {
    const rows = this.rows;
    const um = this.um;
    this.seqs = rows.map((r) => num(r.seq));
    this.times = rows.map((r) => num(r.t_capture));
    this.rel = this.times.map((t) => t - this.times[0]);
    this.distance = rows.map((r) => (num(r.distance) === null ? null : num(r.distance) * um));
    this.speed = rows.map((r, i) => speedAt(rows, i, um));
    this.fps = rows.map((r) => num(r.fps));
  }

  /**
   * µm per frame px and the camera frame size [px]: from serverInfo, else /api/state (a page
   * opened straight on a run).  Runs are replayed on the rig that recorded them.
   */
  async geometry() {
    const s = this.store.get();
    const um = s.info?.um_per_px ?? s.umPerPx;
    const frame = s.info?.frame ? [s.info.frame.width, s.info.frame.height] : s.server?.frame_size;
    if (Number.isFinite(um) && frame) return { um, frameSize: frame };
    try {
      const state = await get("/api/state");
      return { um: state.um_per_px ?? 1, frameSize: state.frame_size ?? [1, 1] };
    } catch {
      return { um: 1, frameSize: [1, 1] };
    }
  }

  setupReplay(run, archive, events, frameSize) {
    const els = { img: $("replay-img"), play: $("replay-play"), speed: $("replay-speed"),
      scrub: $("replay-scrub"), time: $("replay-time") };
    if (!archive?.count) els.img.hidden = true;
    this.overlay = new ReplayOverlay({ canvas: $("replay-overlay"), img: els.img, run, events,
      frameSize, legend: $("replay-legend") });
    const overlay = this.overlay;
    this.replay = new Replay({ runId: run.id, seqs: this.seqs, rel: this.rel, manifest: archive,
      els, onPosition: (i) => {
        this.syncTo(i);
        if (!archive?.count) overlay.show(this.seqs[i]); // no pictures: the overlay alone
      }, onFrame: (seq) => overlay.show(seq) });
  }

  /** The run's events as buttons along the timeline (stacked where they would overlap); a
   * click seeks the replay there. */
  renderMarks() {
    const box = $("replay-marks");
    const buttons = this.marks.map((m) => {
      const b = document.createElement("button");
      b.type = "button";
      b.className = "replay-mark";
      b.dataset.kind = m.kind;
      b.dataset.rel = m.rel.toFixed(3);
      b.style.left = `${(m.frac * 100).toFixed(3)}%`;
      b.textContent = m.label;
      b.title = m.text;
      b.setAttribute("aria-label", `${m.text}: go there`);
      b.addEventListener("click", () => {
        this.replay?.pause();
        this.replay?.seekTime(m.rel, { after: true });
      });
      return b;
    });
    box.replaceChildren(...buttons);
    box.hidden = !buttons.length;
    // centred on their time (translateX(-50%)): measured once laid out
    const rows = stackRows(buttons.map((b) => ({ l: b.offsetLeft - b.offsetWidth / 2,
      r: b.offsetLeft + b.offsetWidth / 2 })));
    buttons.forEach((b, i) => (b.style.top = `${rows[i] * MARK_ROW_PX}px`));
    box.style.height = `${(Math.max(0, ...rows) + 1) * MARK_ROW_PX}px`;
  }

  /** The server confirmed a note/tags edit: the list row and the header follow. */
  noteSaved(runId, saved) {
    const run = this.runs.find((r) => r.id === runId);
    if (run) Object.assign(run, { note: saved.note, tags: saved.tags });
    this.renderList();
    const shown = $("run-tags-shown");
    if (shown) shown.innerHTML = tagChips(saved.tags);
  }

  /** Plot cursors and the "at this frame" values follow the replay position (row i). */
  syncTo(i) {
    const row = this.rows[i];
    for (const c of this.charts) {
      c.setCursor({ left: c.valToPos(this.rel[i], "x"), top: 10 });
      c.root.dataset.cursorSeq = String(this.seqs[i]);
    }
    const kv = [
      ["Run time", `${fmt(this.rel[i], 2)} s`],
      ["Frame", row.seq],
      ["Robot", row["robot.x"] ? `${fmt(num(row["robot.x"]))}, ${fmt(num(row["robot.y"]))} px` : "lost"],
      ["Distance", `${fmt(this.distance[i])} µm`],
      ["Speed", `${fmt(this.speed[i])} µm/s`],
      ["Mode", [row.mode, row.case].filter(Boolean).join(" / ") || "—"],
      ["Loop", `${fmt(this.fps[i], 1)} fps`],
    ];
    const dl = $("replay-now");
    dl.innerHTML = kv.map(([k, v]) => `<dt>${esc(k)}</dt><dd data-key="${esc(k)}">${esc(v)}</dd>`).join("");
  }

  plot(box) {
    /** @type {[string, number[]][]} title, column */
    const specs = [["Distance to target [µm]", this.distance], ["Speed [µm/s]", this.speed],
      ["Loop rate [fps]", this.fps]];
    for (const [title, col] of specs) {
      const div = document.createElement("div");
      div.className = "plot";
      div.style.height = "170px";
      box.append(div);
      const chart = makeChart(div, `${title} vs run time [s]`, [title.split(" [")[0]], { time: false });
      chart.markers = this.marks.map((m) => ({ ...m, t: m.rel })); // x is run time here
      chart.setData([this.rel, col]);
      chart.over.addEventListener("click", () => {
        if (chart.cursor.idx == null || !this.replay) return;
        this.replay.pause();
        this.replay.seekIndex(chart.cursor.idx);
      });
      this.charts.push(chart);
    }
  }
}

/** GET the run's CSV: {text, name} (the server's file name); ApiError on a non-2xx answer. */
async function fetchCsv(runId, signal) {
  let res;
  try {
    res = await fetch(`/api/runs/${runId}/telemetry.csv`, { headers: { "X-Client-Id": clientId() }, signal });
  } catch (err) {
    if (err.name === "AbortError") throw err;
    throw new ApiError(0, `telemetry CSV: server unreachable (${err.message})`);
  }
  const text = await res.text();
  if (!res.ok) {
    let detail = `HTTP ${res.status}`;
    try {
      detail = JSON.parse(text).detail ?? detail;
    } catch {
      /* not JSON: the status says it */
    }
    throw new ApiError(res.status, `telemetry CSV: ${detail}`);
  }
  return { text, name: dispositionName(res.headers.get("Content-Disposition")) };
}

/**
 * Save the run's CSV under the server's name (run-000012_2026-12-17T16-03Z_telemetry.csv):
 * fetched (a failed answer is reported, never saved) and handed over as a blob.
 */
async function downloadCsv(run) {
  let got;
  try {
    got = await fetchCsv(run.id);
  } catch (err) {
    toast(`CSV download failed: ${err.detail || err.message}`);
    return;
  }
  const url = URL.createObjectURL(new Blob([got.text], { type: "text/csv" }));
  const a = Object.assign(document.createElement("a"), { href: url, download: got.name || csvName(run) });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}

function speedAt(rows, i, um) {
  const direct = num(rows[i].speed);
  if (direct !== null) return direct;
  if (i === 0) return null;
  const [a, b] = [rows[i - 1], rows[i]];
  const v = [b.t_capture, a.t_capture, b["robot.x"], a["robot.x"], b["robot.y"], a["robot.y"]].map(num);
  if (v.some((x) => x === null || !Number.isFinite(x)) || v[0] <= v[1]) return null;
  return (Math.hypot(v[2] - v[3], v[4] - v[5]) * um) / (v[0] - v[1]);
}

export function nearestIndex(sorted, value) {
  let lo = 0;
  let hi = sorted.length - 1;
  while (lo < hi) {
    const mid = (lo + hi) >> 1;
    if (sorted[mid] < value) lo = mid + 1;
    else hi = mid;
  }
  if (lo > 0 && Math.abs(sorted[lo - 1] - value) < Math.abs(sorted[lo] - value)) return lo - 1;
  return lo;
}
