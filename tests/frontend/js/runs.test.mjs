// Unit tests of the runs page's pure parts: CSV headers with units, download names, the runs
// filter (controller, tags), note and tag checks, and the replay's overlay state and timeline
// marks (node --test; run by tests/frontend/test_js_units.py).
import assert from "node:assert/strict";
import test from "node:test";

import { parseCsvTable, splitHeader } from "../../../frontend/js/csv.js";
import {
  containRect, countBy, frameTransform, inflationAt, inventory, replayState, stackRows, timelineMarks,
} from "../../../frontend/js/replay_overlay.js";
import { parseTags, tagChips, tagsProblem } from "../../../frontend/js/run_notes.js";
import { dispositionName, filterRuns, runStem } from "../../../frontend/js/runs.js";

test("CSV headers lose their units to the row keys, and the units are kept", () => {
  assert.deepEqual(splitHeader("distance [px]"), ["distance", "px"]);
  assert.deepEqual(splitHeader("speed [µm/s]"), ["speed", "µm/s"]);
  assert.deepEqual(splitHeader("time_utc [ISO 8601]"), ["time_utc", "ISO 8601"]);
  assert.deepEqual(splitHeader("mode"), ["mode", ""]);
  const text = "seq,t [s],time_utc [ISO 8601],robot.x [px],stage.plan [ms],mode\r\n"
    + '4,0.25,2026-12-17T16:03:12.345Z,10.5,1.25,"escape"\n';
  const { rows, units } = parseCsvTable(text);
  assert.deepEqual(rows, [{ seq: "4", t: "0.25", time_utc: "2026-12-17T16:03:12.345Z",
    "robot.x": "10.5", "stage.plan": "1.25", mode: "escape" }]);
  assert.equal(units["robot.x"], "px");
  assert.equal(units.seq, "");
});

test("download names follow the server's: zero-padded id, UTC start to the minute", () => {
  assert.equal(runStem(12, Date.UTC(2026, 11, 17, 16, 3, 59) / 1000), "run-000012_2026-12-17T16-03Z");
  assert.equal(dispositionName('attachment; filename="run-000012_2026-12-17T16-03Z_telemetry.csv"'),
    "run-000012_2026-12-17T16-03Z_telemetry.csv");
  assert.equal(dispositionName("attachment; filename*=UTF-8''run-000012.mp4"), "run-000012.mp4");
  assert.equal(dispositionName(null), null);
});

test("runs filter by controller and tags; #tag matches a tag exactly", () => {
  const runs = [
    { id: 1, status: "success", params: { controller: "rule" }, tags: ["phantom", "flow-2"] },
    { id: 2, status: "fail", params: { controller: "rl" }, tags: ["phantom-old"] },
    { id: 3, status: "abort", params: { controller: "rule" }, tags: [] },
  ];
  assert.deepEqual(filterRuns(runs, "", "", "rule").map((r) => r.id), [1, 3]);
  assert.deepEqual(filterRuns(runs, "", "phantom").map((r) => r.id), [1, 2]);
  assert.deepEqual(filterRuns(runs, "", "#phantom").map((r) => r.id), [1]);
  assert.deepEqual(filterRuns(runs, "fail", "#phantom"), []);
});

test("tags are split on commas or spaces and checked as the server checks them", () => {
  assert.deepEqual(parseTags(" phantom, rl  flow-2,rl "), ["phantom", "rl", "flow-2"]);
  assert.equal(tagsProblem("phantom, rl"), null);
  assert.match(tagsProblem("ok, b/ad"), /"b\/ad" is not a tag/);
  assert.match(tagsProblem(Array.from({ length: 21 }, (_, i) => `t${i}`).join(",")), /At most 20/);
  assert.equal(tagChips(["<x>"]), '<span class="tag" data-tag="&lt;x&gt;">&lt;x&gt;</span>');
});

const RUN = { id: 4, targets: [[100, 100], [300, 200]], waypoints: [[50, 60]],
  params: { arrival_radius: 20, robot_radius: 10 } };
const EVENTS = [
  { t: 10, kind: "run_started", message: "run 4 started" },
  { t: 11, kind: "control", message: "op: set_inflation", data: { action: "set_inflation", obstacle: 7, delta: 15 } },
  { t: 12, kind: "waypoint_reached", message: "waypoint 1 reached" },
  { t: 13, kind: "escape_enter", message: "escape: case_i" },
  { t: 15, kind: "target_reached", message: "target 1 reached" },
  { t: 19, kind: "stale_frame", message: "late" },
  { t: 20, kind: "run_complete", message: "run 4 ended: success" },
];

test("the replay's overlay state at a row: reached points and inflation from the events", () => {
  assert.deepEqual(inflationAt(EVENTS, 10.5), {});
  assert.deepEqual(inflationAt(EVENTS, 11), { 7: 15 });
  assert.equal(countBy(EVENTS, "target_reached", 14.9), 0);
  const row = { seq: 40, t_capture: 16, state: "running", mode: "escape", target_index: 1, case: "case_i",
    robot: { x: 120, y: 110 }, n_obstacles: 2,
    obstacles: [{ id: 7, center: [200, 150], radius: 12 }, { id: 8, center: [250, 40], radius: 9 }] };
  const s = replayState(RUN, row, EVENTS);
  assert.deepEqual(s.robot, [120, 110]);
  assert.deepEqual(s.reached, { targets: 1, waypoints: 1 });
  // the row says which targets are reached, even just before the event's own time
  assert.deepEqual(replayState(RUN, { ...row, t_capture: 14.99 }, EVENTS).reached, { targets: 1, waypoints: 1 });
  assert.deepEqual(replayState(RUN, { ...row, mode: "arrived" }, EVENTS).reached.targets, 2);
  assert.deepEqual(replayState(RUN, { ...row, target_index: 0, t_capture: 11.5 }, EVENTS).reached,
    { targets: 0, waypoints: 0 });
  assert.deepEqual(s.server.inflation, { 7: 15 });
  const inv = inventory(s);
  assert.equal(inv.drawn.zones, 2);
  assert.equal(inv.drawn.escape, "case_i");
  assert.equal(inv.drawn.path, null); // not in this recording …
  assert.ok(inv.missing.includes("the planned path")); // … and the page says so
  const withPath = inventory(replayState(RUN, { ...row, path: [[120, 110], [300, 200]], escape_zone: null }, EVENTS));
  assert.equal(withPath.drawn.path, 2);
  assert.ok(!withPath.missing.includes("the planned path"));
  const early = inventory(replayState(RUN, { ...row, obstacles: [] }, EVENTS));
  assert.ok(early.missing.some((m) => m.startsWith("the safety zones")));
});

test("frame px map onto the picture as object-fit: contain shows it", () => {
  const rect = containRect(400, 300, 512, 512); // a square picture in a wide box
  assert.deepEqual(rect, { left: 50, top: 0, width: 300, height: 300 });
  const t = frameTransform(rect, 2000); // the camera frame is 2000 px wide
  assert.equal(t.scale, 0.15);
  assert.deepEqual(t.toScreen(1000, 2000), [200, 300]);
  assert.deepEqual(containRect(0, 10, 5, 5), { left: 0, top: 0, width: 0, height: 0 });
});

test("events become timeline marks at their run time; routine events do not", () => {
  const marks = timelineMarks(EVENTS, 10, 10);
  assert.deepEqual(marks.map((m) => [m.kind, m.label, m.rel, m.frac]), [
    ["run_started", "▶", 0, 0], ["waypoint_reached", "W1", 2, 0.2], ["escape_enter", "E▸", 3, 0.3],
    ["target_reached", "T1", 5, 0.5], ["run_ended", "■", 10, 1],
  ]);
  assert.equal(marks[3].text, "target 1 reached at 5.0 s");
});

test("timeline marks that would overlap are stacked on rows, the others stay on the first", () => {
  const spans = [[0, 20], [15, 35], [30, 50], [40, 60], [100, 120], [110, 130]].map(([l, r]) => ({ l, r }));
  assert.deepEqual(stackRows(spans), [0, 1, 0, 1, 0, 1]);
  assert.deepEqual(stackRows([{ l: 0, r: 30 }, { l: 5, r: 35 }, { l: 10, r: 40 }]), [0, 1, 2]);
  assert.deepEqual(stackRows([]), []);
});
