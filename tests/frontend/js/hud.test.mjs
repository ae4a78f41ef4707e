// Unit tests of the HUD's pure helpers (node --test; run by tests/frontend/test_js_units.py).
import assert from "node:assert/strict";
import test from "node:test";

import { caseText, modeText, robotText, scaleBar, stageRows } from "../../../frontend/js/hud.js";
import { pointsAlong } from "../../../frontend/js/overlay.js";

test("the escape case reads in plain words, and no case reads as none", () => {
  assert.equal(caseText("case_i"), "Escape: obstacle ahead (Case I)");
  assert.equal(caseText("case_ii"), "Escape: inside a safety zone (Case II)");
  assert.equal(caseText("rl"), "Escape: learned policy (RL)");
  assert.equal(caseText("none"), null);
  assert.equal(caseText(null), null);
  assert.equal(modeText("hold"), "holding: field off");
});

test("the scale bar is the longest round length that fits, in µm or mm", () => {
  // 0.5 µm/px at 0.3 CSS px per frame px: 0.6 CSS px per µm; 120 px fit 200 µm
  assert.deepEqual(scaleBar(0.5, 0.3), { um: 200, css: 120, label: "200 µm" });
  const zoomed = scaleBar(0.5, 4.8); // 9.6 CSS px per µm: 10 µm = 96 px
  assert.equal(zoomed.um, 10);
  assert.ok(Math.abs(zoomed.css - 96) < 1e-9);
  assert.equal(scaleBar(20, 0.5).label, "2 mm");
  assert.equal(scaleBar(null, 1), null);
  assert.equal(scaleBar(0.5, NaN), null);
});

test("stage rows put the main stages first and format milliseconds", () => {
  const rows = stageRows({ mask: 1.234, total: 19.1, pipeline: 21.456, coils: 0.5, bad: NaN });
  assert.deepEqual(rows, [["pipeline", "21.5"], ["coils", "0.50"], ["mask", "1.23"], ["total", "19.1"]]);
});

test("the robot line gives its state, position and speed", () => {
  const tel = { robot_state: "tracking" };
  assert.equal(robotText(tel, [60.4, 59.6], 84.7), "tracked at 60, 60 px · 85 µm/s");
  assert.equal(robotText({ robot_state: "lost" }, null, NaN), "LOST (coils off)");
  assert.equal(robotText({ robot_state: "unselected" }, null, 3), "not selected");
});

test("the path's dots fall every step along it, across its vertices, short of its end", () => {
  const dots = pointsAlong([[0, 0], [30, 0], [30, 100]], 40);
  assert.deepEqual(dots, [[30, 10], [30, 50]]); // at 40 and 80 px; 120 is within 20 px of the end
  assert.deepEqual(pointsAlong([[0, 0], [10, 0]], 40), []);
  assert.deepEqual(pointsAlong([[5, 5], [5, 5], [5, 105]], 40), [[5, 45]]); // a zero leg; 80 is 20 px short
});
