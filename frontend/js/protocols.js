// @ts-check
// Protocols (README "Protocols"; issue #20): the live page's Protocol panel, shown while one
// runs (trial k of n, repeat, ETA, Pause/Resume, Skip, Abort; a characterisation's step k of
// n; the buttons need control, like every control) and, once it ended, with how it ended until
// dismissed; fed by `op: protocol` on /ws; and the Protocols page (#/protocols,
// #/protocols/ID): the list, and one protocol's report (each trial's success rate with its 95 %
// Wilson interval, time to target, path against the plan, every attempt with its run; a
// characterisation's fitted parameters with their standard errors, its figure and steps) with
// its CSV, Parquet, SVG and PDF exports.  Starting one from the page: protocol_start.js.

import { get, post } from "./api.js";
import { $, esc } from "./dom.js";
import { duration } from "./progress.js";
import { toast } from "./toast.js";

const ENDED = ["completed", "stopped", "aborted"];
const button = (id) => /** @type {HTMLButtonElement} */ (document.getElementById(id));

/** "trial 2 of 3 · repeat 4 of 5" for a progress record (the trial and repeat from 1); a
 * characterisation's "step 3 of 8 · 30 Hz". */
export function where(p, spec = null) {
  const cur = p.current;
  const sweep = p.kind && p.kind !== "trials";
  if (!cur) {
    if (!ENDED.includes(p.state)) return "starting";
    return `${p.done} of ${p.n_repeats} ${sweep ? "steps" : "repeats"} done`;
  }
  if (sweep) return `step ${cur.repeat + 1} of ${p.n_repeats}${cur.label ? ` · ${cur.label}` : ""}`;
  const repeats = spec?.trials?.[cur.trial]?.repeats;
  const of = repeats ? ` of ${repeats}` : "";
  const retry = cur.attempt ? ` (retry ${cur.attempt})` : "";
  return `trial ${cur.trial + 1} of ${p.n_trials} · repeat ${cur.repeat + 1}${of}${retry}`;
}

/** Whether progress `p` is older than `shown` (same protocol: fewer attempts, or not ended
 * while `shown` has). */
export function isOlder(p, shown) {
  if (!shown || shown.id !== p.id) return false;
  if (p.attempts.length !== shown.attempts.length) return p.attempts.length < shown.attempts.length;
  return ENDED.includes(shown.state) && !ENDED.includes(p.state);
}

const pct = (v) => (v === null || v === undefined ? "—" : `${Math.round(v * 100)}%`);
const num = (v, d = 1) => (v === null || v === undefined || !Number.isFinite(v) ? "—" : v.toFixed(d));

export class ProtocolPanel {
  constructor(store) {
    this.store = store;
    this.progress = null;
    this.spec = null;
    button("proto-pause").addEventListener("click", () => {
      const paused = this.progress?.state === "paused";
      this.act(paused ? "resume" : "pause");
    });
    button("proto-skip").addEventListener("click", () => this.act("skip"));
    button("proto-abort").addEventListener("click", () => this.act("abort"));
    button("proto-dismiss").addEventListener("click", () => {
      this.dismissed = this.progress?.id ?? null;
      this.render(this.store.get());
    });
    this.dismissed = null; // the ended protocol whose outcome was dismissed
  }

  /** The newest protocol, on every (re)connection: one running when the page opens, or how
   * the one shown went on while the link was down (an ended one is not shown afresh). */
  async load() {
    try {
      const [newest] = await get("/api/protocols?limit=1");
      const shown = this.progress;
      if (newest && (shown ? newest.id >= shown.id : !ENDED.includes(newest.state))) {
        this.onProgress(newest);
      }
    } catch {
      /* the link: the status bar says so */
    }
  }

  /** A progress record (`op: protocol`, or a REST answer); one older than the one shown (a
   * steering answer that arrives after the push of the protocol's end) is ignored. */
  onProgress(p) {
    if (isOlder(p, this.progress)) return;
    const fresh = this.progress?.id !== p.id;
    this.progress = p;
    if (fresh) this.loadSpec(p.id);
    this.render(this.store.get());
  }

  async loadSpec(id) {
    try {
      this.spec = (await get(`/api/protocols/${id}`)).spec;
      this.render(this.store.get());
    } catch {
      this.spec = null;
    }
  }

  async act(verb) {
    const p = this.progress;
    if (!p) return;
    if (verb === "abort" && !window.confirm(`Abort protocol ${p.id}? Its run stops, coils to zero.`)) return;
    try {
      this.onProgress(await post(`/api/protocols/${p.id}/${verb}`));
    } catch (err) {
      toast(`Protocol ${verb} refused: ${err.detail || err.message}`);
    }
  }

  render(s) {
    const p = this.progress;
    const panel = $("protocol-panel");
    const ended = Boolean(p && ENDED.includes(p.state));
    panel.hidden = !p || (ended && this.dismissed === p.id);
    if (!p || panel.hidden) return;
    panel.dataset.state = p.state;
    $("proto-steer").hidden = ended;
    button("proto-dismiss").hidden = !ended;
    $("proto-name").textContent = `Protocol ${p.id}: ${p.name}`;
    $("proto-where").textContent = where(p, this.spec);
    $("proto-state").textContent = p.state;
    $("proto-state").title = p.reason || "";
    $("proto-eta").textContent = ended ? "" : `ETA ${duration(p.eta_s ?? NaN)}`;
    const bar = /** @type {HTMLProgressElement} */ (document.getElementById("proto-bar"));
    bar.max = p.n_repeats;
    bar.value = p.done;
    const paused = p.state === "paused";
    button("proto-pause").textContent = paused ? "Resume" : "Pause";
    for (const id of ["proto-pause", "proto-skip", "proto-abort"]) {
      button(id).disabled = !s.canControl;
      button(id).title = s.canControl ? "" : "Take control to steer the protocol";
    }
    /** @type {HTMLAnchorElement} */ ($("proto-report")).href = `#/protocols/${p.id}`;
  }
}

export class ProtocolsPage {
  constructor() {
    $("protocols-refresh").addEventListener("click", () => this.show(this.selected));
    this.selected = null;
  }

  async show(id) {
    this.selected = id;
    try {
      this.renderList(await get("/api/protocols?limit=200"));
    } catch (err) {
      toast(`Protocols: ${err.detail || err.message}`);
    }
    if (id) await this.detail(id);
    else $("protocol-detail").innerHTML = '<p class="muted">Select a protocol.</p>';
  }

  renderList(list) {
    const rows = list.map((p) => `<tr data-id="${p.id}"${p.id === this.selected ? ' aria-selected="true"' : ""}>
      <td><a href="#/protocols/${p.id}">${p.id}</a></td><td>${esc(p.name)}</td>
      <td data-state="${esc(p.state)}">${esc(p.state)}</td>
      <td>${p.done}/${p.n_repeats}</td><td>${esc(new Date(p.started_at * 1000).toLocaleString())}</td></tr>`);
    $("protocols-table").querySelector("tbody").innerHTML = rows.join("")
      || '<tr><td colspan="5" class="muted">No protocol yet: POST /api/protocols or parkour protocol run.</td></tr>';
  }

  async detail(id) {
    const box = $("protocol-detail");
    try {
      const [record, report] = await Promise.all([get(`/api/protocols/${id}`),
        get(`/api/protocols/${id}/report`)]);
      box.innerHTML = this.reportHtml(record, report);
    } catch (err) {
      box.innerHTML = `<p class="muted">${esc(err.detail || err.message)}</p>`;
    }
  }

  reportHtml(record, report) {
    if (report.kind === "speed" || report.kind === "flow") return this.sweepHtml(record, report);
    const p = record.progress;
    const base = `/api/protocols/${p.id}`;
    const rate = (t, label) => `<tr><th scope="row">${esc(label)}</th><td>${t.successes}/${t.n}</td>
      <td>${pct(t.rate)}</td><td>${pct(t.ci_low)}–${pct(t.ci_high)}</td>
      <td>${num(t.time_to_target_s)}</td><td>${num(t.path_ratio, 2)}</td></tr>`;
    const trials = report.trials.map((t) => rate(t, t.name || `trial ${t.trial + 1}`));
    const attempts = p.attempts.map((a) => `<tr data-outcome="${esc(a.outcome)}">
      <td>${a.trial + 1}</td><td>${a.repeat + 1}</td><td>${a.attempt}</td>
      <td>${a.run_id === null ? "—" : `<a href="#/runs/${a.run_id}">${a.run_id}</a>`}</td>
      <td>${esc(a.outcome)}</td><td>${esc(a.reason)}</td><td>${num(a.duration_s)}</td>
      <td>${num(a.path_px, 0)}</td><td>${num(a.plan_px ?? a.straight_px, 0)}</td></tr>`);
    return `${header(p, "repeats")}
      <p class="proto-exports" aria-label="Export the report">Export: ${exportLinks(p.id)}</p>
      <table class="proto-rates" aria-label="Success rates"><thead><tr><th scope="col">Trial</th>
        <th scope="col">Successes</th><th scope="col">Rate</th><th scope="col">95 % CI (Wilson)</th>
        <th scope="col">Time to target [s]</th><th scope="col">Path / plan</th></tr></thead>
        <tbody>${trials.join("")}${rate(report.overall, "all")}</tbody></table>
      <img class="proto-figure" src="${base}/figure.svg?done=${p.done}" alt="Success rates and times to target">
      <h3>Attempts</h3>
      <div class="runs-scroll"><table id="protocol-attempts" aria-label="Attempts"><thead><tr>
        <th scope="col">Trial</th><th scope="col">Repeat</th><th scope="col">Attempt</th><th scope="col">Run</th>
        <th scope="col">Outcome</th><th scope="col">Reason</th><th scope="col">Time [s]</th>
        <th scope="col">Path [px]</th><th scope="col">Plan [px]</th></tr></thead>
        <tbody>${attempts.join("")}</tbody></table></div>`;
  }

  /** A characterisation's report: the fitted parameters with their standard errors, the
   * figure (points and the fitted model), the exports, and each step. */
  sweepHtml(record, report) {
    const p = record.progress;
    const base = `/api/protocols/${p.id}`;
    const at = (q) => (q.frequency_hz === null ? "" : ` at ${q.frequency_hz} Hz`);
    const params = report.parameters.map((q) => `<tr data-name="${esc(q.name)}"><th scope="row">${esc(q.symbol)}${esc(at(q))}</th>
      <td>${num(q.value, 4)}</td><td>${q.stderr === null ? "—" : `± ${q.stderr.toPrecision(2)}`}</td>
      <td>${esc(q.unit)}</td></tr>`);
    const fit = report.fit_error ? `<p class="muted">Not fitted: ${esc(report.fit_error)}</p>`
      : `<p class="muted">RMS residual ${num(report.rms_um_s, 2)} µm/s over ${report.rows.length} points.</p>`;
    const steps = p.attempts.map((a) => `<tr data-outcome="${esc(a.outcome)}"><td>${a.repeat + 1}</td>
      <td>${esc(a.outcome)}</td><td>${esc(a.reason)}</td><td>${num(a.duration_s)}</td></tr>`);
    const figure = report.kind === "speed" ? "Speed against rotation frequency with the fitted model (Fig. 8D)"
      : "Net velocity against mean flow speed, upstream and downstream, with the fitted model (Fig. 8G)";
    return `${header(p, "steps")}
      <p class="proto-exports" aria-label="Export the report">Export: ${exportLinks(p.id)}</p>
      <table class="proto-rates" id="protocol-fit" aria-label="Fitted parameters"><thead><tr>
        <th scope="col">Parameter</th><th scope="col">Value</th><th scope="col">Standard error</th>
        <th scope="col">Unit</th></tr></thead><tbody>${params.join("")}</tbody></table>
      ${fit}
      <img class="proto-figure" src="${base}/figure.svg?done=${p.done}" alt="${figure}">
      <h3>Steps</h3>
      <div class="runs-scroll"><table id="protocol-attempts" aria-label="Steps"><thead><tr>
        <th scope="col">Step</th><th scope="col">Outcome</th><th scope="col">Measured</th>
        <th scope="col">Time [s]</th></tr></thead><tbody>${steps.join("")}</tbody></table></div>`;
  }
}

/** The report's title and state line. */
function header(p, what) {
  return `<h2>Protocol ${p.id}: ${esc(p.name)}</h2>
      <p id="protocol-state" data-state="${esc(p.state)}">${esc(p.state)}${p.reason ? `: ${esc(p.reason)}` : ""}
        · ${p.done} of ${p.n_repeats} ${what} · started by ${esc(p.operator)}</p>`;
}

/** The CSV, Parquet, SVG and PDF downloads of protocol `id`. */
function exportLinks(id) {
  return [["report.csv", "CSV"], ["report.parquet", "Parquet"], ["figure.svg", "SVG"], ["figure.pdf", "PDF"]]
    .map(([f, label]) => `<a class="proto-export" href="/api/protocols/${id}/${f}" download>${label}</a>`)
    .join(" ");
}
