// Runs page (#/runs, #/runs/ID): history, run details, telemetry plots, CSV download and the
// recorded video played in sync with the telemetry (plot cursor follows video.currentTime,
// mapped to a frame seq through the segment's first_seq..last_seq range; a click on a plot
// seeks the video).

import { get } from "./api.js";
import { makeChart } from "./charts.js";
import { num, parseCsv } from "./csv.js";
import { toast } from "./toast.js";

const $ = (id) => document.getElementById(id);
const esc = (v) => String(v ?? "—").replace(/[&<>"]/g, (c) => `&#${c.charCodeAt(0)};`);
const when = (t) => (t ? new Date(t * 1000).toLocaleString() : "—");

export class RunsPage {
  constructor(store) {
    this.store = store;
    this.charts = [];
    $("runs-refresh").addEventListener("click", () => this.list());
  }

  async show(runId) {
    await this.list(runId);
    if (runId) await this.detail(runId);
  }

  async list(selected) {
    let runs;
    try {
      runs = await get("/api/runs?limit=200");
    } catch (err) {
      toast(`Runs: ${err.detail}`);
      return;
    }
    const body = $("runs-table").querySelector("tbody");
    body.replaceChildren(...runs.map((r) => this.row(r, selected)));
  }

  row(r, selected) {
    const tr = document.createElement("tr");
    tr.dataset.runId = r.id;
    tr.tabIndex = 0;
    tr.setAttribute("aria-selected", String(Number(selected) === r.id));
    const dur = r.ended_at ? `${(r.ended_at - r.started_at).toFixed(1)} s` : "running";
    tr.innerHTML = `<td>${r.id}</td><td>${esc(when(r.started_at))}</td><td>${dur}</td>`
      + `<td class="status-${esc(r.status)}" title="${esc(r.reason)}">${esc(r.status)}</td>`
      + `<td>${r.n_frames}</td>`;
    const open = () => (location.hash = `#/runs/${r.id}`);
    tr.addEventListener("click", open);
    tr.addEventListener("keydown", (e) => e.key === "Enter" && open());
    return tr;
  }

  async detail(runId) {
    const box = $("run-detail");
    let run, csv, events, video;
    try {
      [run, csv, events, video] = await Promise.all([
        get(`/api/runs/${runId}`),
        fetch(`/api/runs/${runId}/telemetry.csv`).then((r) => r.text()),
        get(`/api/runs/${runId}/events`),
        get(`/api/runs/${runId}/video`),
      ]);
    } catch (err) {
      box.innerHTML = `<p class="muted">Run ${esc(runId)}: ${esc(err.detail || err.message)}</p>`;
      return;
    }
    for (const c of this.charts) c.destroy();
    this.charts = [];
    this.rows = parseCsv(csv);
    box.innerHTML = this.template(run, events, video);
    this.setupVideo(box.querySelector("video"), video.segments);
    this.plot(box.querySelector(".run-plots"));
  }

  template(run, events, video) {
    const params = Object.entries(run.params || {})
      .map(([k, v]) => `<dt>${esc(k)}</dt><dd>${esc(v)}</dd>`).join("");
    const pts = (p) => (p || []).map(([x, y]) => `(${Math.round(x)}, ${Math.round(y)})`).join(" → ");
    const evs = events.slice(-200).map((e) => `<li data-severity="${esc(e.severity)}">`
      + `<span class="sev sev-${esc(e.severity)}">${esc(e.severity)}</span>${esc(e.kind)}: ${esc(e.message)}</li>`).join("");
    const hasVideo = video.segments.length > 0;
    return `<h2>Run ${run.id} <span class="status-${esc(run.status)}">${esc(run.status)}</span></h2>
      <div class="run-detail-grid">
        <div>
          <dl class="kv"><dt>Exit</dt><dd>${esc(run.status)}: ${esc(run.reason)}</dd>
            <dt>Started</dt><dd>${esc(when(run.started_at))}</dd><dt>Ended</dt><dd>${esc(when(run.ended_at))}</dd>
            <dt>Operator</dt><dd>${esc(run.operator)}</dd><dt>Software</dt><dd>${esc(run.software_version)}</dd>
            <dt>Frames</dt><dd>${esc(run.n_telemetry)}</dd>
            <dt>Targets</dt><dd>${esc(pts(run.targets))}</dd><dt>Waypoints</dt><dd>${esc(pts(run.waypoints) || "none")}</dd>
            ${params}</dl>
          <a class="download" id="csv-download" href="/api/runs/${run.id}/telemetry.csv"
             download="run_${run.id}_telemetry.csv">Download telemetry CSV</a>
        </div>
        <div>
          ${hasVideo ? `<video controls preload="metadata" aria-label="Recorded video of run ${run.id}"></video>
            <input type="range" id="video-scrub" min="0" max="${Math.max(0, this.rows.length - 1)}" value="0"
                   step="1" aria-label="Replay position (telemetry row)">
            <p class="muted" id="video-pos" aria-live="off">frame —</p>` : '<p class="muted">No video recorded for this run.</p>'}
        </div>
      </div>
      <div class="run-plots"></div>
      <h2>Events</h2><ol class="event-log run-events">${evs}</ol>`;
  }

  setupVideo(video, segments) {
    this.video = video;
    this.segments = segments.filter((s) => s.n_frames > 0);
    this.segIdx = 0;
    if (!video) return;
    if (!this.segments.length) {
      this.video = null;
      video.hidden = true;
      $("video-pos").textContent = "The video is still being written: reopen this run in a moment.";
      return;
    }
    segments = this.segments;
    video.src = segments[0].url;
    video.addEventListener("ended", () => {
      if (this.segIdx + 1 < segments.length) {
        this.segIdx += 1;
        video.src = segments[this.segIdx].url;
        video.play().catch(() => {});
      }
    });
    video.addEventListener("error", () => {
      $("video-pos").textContent = "This browser cannot play the recorded video "
        + "(the server records mp4v by default; PARKOUR_VIDEO_CODEC=vp80 records WebM).";
    });
    const follow = () => {
      this.syncCursor();
      if (!video.paused && !video.ended) requestAnimationFrame(follow);
    };
    video.addEventListener("play", follow);
    video.addEventListener("seeked", () => this.syncCursor());
    $("video-scrub").addEventListener("input", (e) => this.seekTo(Number(e.target.value)));
    video.addEventListener("timeupdate", () => this.syncCursor());
  }

  /** Frame seq shown by the video now: linear in the segment's seq range. */
  currentSeq() {
    const seg = this.segments[this.segIdx];
    const frames = Math.max(1, seg.n_frames - 1);
    const i = Math.min(frames, Math.max(0, Math.round(this.video.currentTime * seg.fps)));
    return seg.first_seq + ((seg.last_seq - seg.first_seq) * i) / frames;
  }

  syncCursor() {
    if (!this.video || !this.rows?.length) return;
    const seq = this.currentSeq();
    const idx = nearestIndex(this.seqs, seq);
    const t = this.times[idx];
    this.video.dataset.seq = String(Math.round(seq));
    const scrub = $("video-scrub");
    if (scrub && document.activeElement !== scrub) scrub.value = String(idx);
    $("video-pos").textContent = `frame ${Math.round(seq)} · t ${(t - this.times[0]).toFixed(2)} s`;
    for (const c of this.charts) {
      c.setCursor({ left: c.valToPos(t - this.times[0], "x"), top: 10 });
      c.root.dataset.cursorSeq = String(this.seqs[idx]);
    }
  }

  seekTo(idx) {
    if (!this.video || !this.segments.length) return;
    const seq = this.seqs[idx];
    const k = Math.max(0, this.segments.findIndex((s) => seq >= s.first_seq && seq <= s.last_seq));
    const seg = this.segments[k];
    const frac = (seq - seg.first_seq) / Math.max(1, seg.last_seq - seg.first_seq);
    const seek = () => (this.video.currentTime = (frac * Math.max(0, seg.n_frames - 1)) / seg.fps);
    if (k !== this.segIdx) {
      this.segIdx = k;
      this.video.src = seg.url;
      this.video.addEventListener("loadedmetadata", seek, { once: true });
    } else seek();
  }

  plot(box) {
    const rows = this.rows;
    const um = this.store.get().info?.um_per_px ?? 1;
    this.seqs = rows.map((r) => num(r.seq));
    this.times = rows.map((r) => num(r.t_capture));
    this.rel = this.times.map((t) => t - this.times[0]);
    const distance = rows.map((r) => (num(r.distance) === null ? null : num(r.distance) * um));
    const speed = rows.map((r, i) => speedAt(rows, i, um));
    const fps = rows.map((r) => num(r.fps));
    const specs = [["Distance to target [µm]", [distance]], ["Speed [µm/s]", [speed]], ["Loop rate [fps]", [fps]]];
    for (const [title, cols] of specs) {
      const div = document.createElement("div");
      div.className = "plot";
      div.style.height = "170px";
      box.append(div);
      const chart = makeChart(div, `${title} vs run time [s]`, [title.split(" [")[0]], { time: false });
      chart.setData([this.rel, ...cols]);
      chart.over.addEventListener("click", () => chart.cursor.idx != null && this.seekTo(chart.cursor.idx));
      this.charts.push(chart);
    }
  }
}

function speedAt(rows, i, um) {
  const direct = num(rows[i].speed_um_s);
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
