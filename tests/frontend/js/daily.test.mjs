// Unit tests of the daily-work modules: per-panel store subscriptions, run progress and ETA,
// plot gaps, markers, backfill rows and tick spacing, the runs filter and download names, and
// which events notify (node --test; run by tests/frontend/test_js_units.py).
import assert from "node:assert/strict";
import test from "node:test";

import { timeSplits, timeStep } from "../../../frontend/js/charts.js";
import { noteForEvent, noteForRun } from "../../../frontend/js/notify.js";
import { isGap, markerFor, rowFromCsv, withGaps } from "../../../frontend/js/plots.js";
import {
  duration, etaSeconds, foldEvent, foldTelemetry, newProgress, outcomeText, reachedNumber,
  remainingPx, targetWords,
} from "../../../frontend/js/progress.js";
import { csvName, filterRuns, segmentName } from "../../../frontend/js/runs.js";
import { createStore, sliceChanged } from "../../../frontend/js/store.js";

function syncStore(initial) {
  const queue = [];
  const store = createStore(initial, { schedule: (fn) => queue.push(fn) });
  const flush = () => queue.splice(0).forEach((fn) => fn());
  return { store, flush };
}

test("a subscriber runs only when a key it declared changed", () => {
  const { store, flush } = syncStore({ telemetry: null, lease: null, now: 0 });
  const calls = { now: 0, access: 0, all: 0 };
  store.subscribe(() => calls.now++, { name: "now", keys: ["telemetry"] });
  store.subscribe(() => calls.access++, { name: "access", keys: ["lease"] });
  store.subscribe(() => calls.all++, { name: "all" });
  assert.deepEqual(calls, { now: 1, access: 1, all: 1 }); // each renders once on subscribe
  for (let i = 0; i < 10; i++) {
    store.set({ telemetry: { seq: i } });
    flush();
  }
  assert.deepEqual(calls, { now: 11, access: 1, all: 11 });
  store.set({ lease: { holder: "a" } });
  store.set({ telemetry: { seq: 99 } }); // two sets, one flush
  flush();
  assert.deepEqual(calls, { now: 12, access: 2, all: 12 });
  const lease = store.get().lease;
  store.set({ lease }); // same identity: nothing to redraw
  flush();
  assert.equal(calls.access, 2);
  assert.deepEqual(store.renders, { now: 12, access: 2, all: 13 });
  assert.equal(sliceChanged({ a: 1 }, { a: 1 }, ["a"]), false);
  assert.equal(sliceChanged(null, { a: 1 }, ["a"]), true);
});

test("progress folds events and telemetry of its own run only", () => {
  let p = newProgress(7, 100);
  p = foldEvent(p, { run_id: 7, kind: "waypoint_reached", message: "waypoint 1 reached" }, 3);
  p = foldEvent(p, { run_id: 7, kind: "target_reached", message: "target 1 reached" }, 3);
  p = foldEvent(p, { run_id: 6, kind: "target_reached", message: "target 3 reached" }, 3);
  assert.deepEqual([p.waypoints, p.targets], [1, 1]);
  p = foldTelemetry(p, { run_id: 7, target_index: 2, t_capture: 10 }, 40);
  assert.equal(p.targets, 2);
  assert.equal(p.speed, 40);
  p = foldTelemetry(p, { run_id: 7, target_index: 1, t_capture: 13 }, 100); // never goes back
  assert.equal(p.targets, 2);
  assert.ok(p.speed > 40 && p.speed < 100, p.speed); // smoothed, τ = 3 s
  assert.equal(foldEvent(p, { run_id: 7, kind: "targets_complete" }, 3).targets, 3);
  assert.equal(reachedNumber("target_reached", "target 12 reached"), 12);
  assert.equal(reachedNumber("escape_enter", "target 1 reached"), null);
});

test("remaining path goes through the waypoints left, then the targets left; ETA from speed", () => {
  const targets = [[100, 0], [100, 100]];
  const waypoints = [[50, 0]];
  const p = { ...newProgress(1), targets: 0, waypoints: 0 };
  assert.equal(remainingPx([0, 0], targets, waypoints, p), 200);
  assert.equal(remainingPx([0, 0], targets, waypoints, { ...p, waypoints: 1 }), 200);
  assert.equal(remainingPx([100, 50], targets, waypoints, { ...p, targets: 1, waypoints: 1 }), 50);
  assert.equal(remainingPx([0, 0], targets, [], { ...p, targets: 2 }), 0);
  assert.ok(Number.isNaN(remainingPx(null, targets, [], p)));
  assert.equal(etaSeconds(200, 40), 5);
  assert.equal(etaSeconds(200, 0.5), null); // not moving: no ETA
  assert.equal(duration(75), "1:15");
  assert.equal(duration(3725), "1:02:05");
  assert.equal(targetWords({ targets: 1 }, 3, true), "target 2 of 3");
  assert.equal(targetWords({ targets: 3 }, 3, false), "3 of 3 targets reached");
});

test("the outcome names the status, the reason and the duration", () => {
  const run = { id: 4, status: "fail", reason: "robot lost for 25 frames", started_at: 10, ended_at: 22 };
  assert.equal(outcomeText(run), "Run 4: Failed (robot lost for 25 frames) after 0:12");
  assert.equal(noteForRun(run).title, "Run 4 failed");
  assert.equal(noteForRun({ ...run, status: "success" }).title, "Run 4 finished");
});

test("lines break across idle gaps and between runs", () => {
  assert.equal(isGap({ t: 0, run: 1 }, { t: 0.1, run: 1 }), false);
  assert.equal(isGap({ t: 0, run: 1 }, { t: 2, run: 1 }), true);
  assert.equal(isGap({ t: 0, run: null }, { t: 0.1, run: 3 }), true);
  const rows = withGaps([{ t: 0, run: 1 }, { t: 0.1, run: 1 }, { t: 5, run: 1 }, { t: 5.1, run: 2 }]);
  assert.deepEqual(rows.map((r) => (r.gap ? "gap" : r.t)), [0, 0.1, "gap", 5, "gap", 5.1]);
  assert.equal(rows[2].t, 2.55);
});

test("events become plot markers; stored CSV rows become samples in µm", () => {
  assert.deepEqual(markerFor({ id: 3, t: 5, kind: "target_reached", message: "target 2 reached" }),
    { t: 5, kind: "target_reached", id: 3, label: "T2" });
  assert.equal(markerFor({ id: 4, t: 6, kind: "robot_lost", message: "run 2 ended: fail: lost", data: { run: 2 } }).kind,
    "run_ended");
  assert.equal(markerFor({ id: 5, t: 6, kind: "stale_frame", message: "late" }), null);
  assert.equal(markerFor({ id: 6, t: 7, kind: "estop", message: "E-stop" }).label, "STOP");
  const row = rowFromCsv({ t_capture: "12.5", run_id: "3", distance: "100", speed: "", fps: "9.5",
    "stage.pipeline": "80", "stage.coils": "" }, 0.2);
  assert.deepEqual(row, { t: 12.5, run: 3, distance: 20, speed: null, loopFps: 9.5, streamFps: null,
    stage: { pipeline: 80 }, currents: null });
  const coils = rowFromCsv({ t_capture: "1", "currents.x": "0.39", "currents.y": "0", "currents.z": "0.15" }, 1);
  assert.deepEqual(coils.currents, [0.39, 0, 0.15]); // the CSV's currents.x [A] … columns
});

test("time ticks leave room for their labels", () => {
  for (const [range, width] of [[60, 180], [60, 900], [30, 300], [300, 240], [120, 200]]) {
    const step = timeStep(range, width, 56);
    const splits = timeSplits(1000, 1000 + range, step);
    const px = (step / range) * width;
    assert.ok(px >= 56 + 14, `${range} s over ${width} px: ${step} s apart is ${px} px`);
    assert.ok(splits.every((t) => t % step === 0 && t >= 1000 && t <= 1000 + range));
  }
  assert.equal(timeStep(60, 900, 56), 5);
});

test("runs filter by status and text; downloads have meaningful names", () => {
  const runs = [
    { id: 1, status: "success", reason: "all targets reached", params: { controller: "rule" } },
    { id: 2, status: "fail", reason: "robot lost", note: "new flow cell", params: { controller: "rl" } },
    { id: 3, status: "abort", reason: "E-stop", params: { controller: "none" } },
  ];
  assert.deepEqual(filterRuns(runs, "fail", "").map((r) => r.id), [2]);
  assert.deepEqual(filterRuns(runs, "", "flow").map((r) => r.id), [2]);
  assert.deepEqual(filterRuns(runs, "", "agp only").map((r) => r.id), [3]);
  assert.deepEqual(filterRuns(runs, "success", "lost"), []);
  assert.equal(csvName({ id: 7, started_at: 1.7e9 }), "run-000007_2023-11-14T22-13Z_telemetry.csv");
  assert.equal(segmentName(7, { idx: 0, url: "/api/runs/7/video/0.mp4" }), "run-000007.mp4");
  assert.equal(segmentName(7, { idx: 1, url: "/api/runs/7/video/1.mp4" }, 3), "run-000007_part-02.mp4");
  assert.equal(segmentName(7, { idx: 0, url: "/x/0.mp4", filename: "run-000007.mp4" }), "run-000007.mp4");
});

test("robot lost and E-stop notify; routine events do not", () => {
  assert.equal(noteForEvent({ kind: "robot_lost", run_id: 2, message: "run 2 ended: fail" }).title, "Robot lost");
  assert.equal(noteForEvent({ kind: "estop", message: "E-stop by op" }).title, "E-STOP");
  assert.equal(noteForEvent({ kind: "target_reached", message: "target 1 reached" }), null);
});
