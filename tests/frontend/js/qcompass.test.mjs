// Unit tests of the DQN compass's bars (node --test; run by tests/frontend/test_js_units.py).
import assert from "node:assert/strict";
import test from "node:test";

import { compassBars } from "../../../frontend/js/qcompass.js";

test("a bar per action, its length the Q between the frame's lowest and highest", () => {
  const q = [1, 2, 3, 4, 5, 6, 7, 8, 9];
  const bars = compassBars({ q, allowed: Array(9).fill(true) });
  assert.equal(bars.length, 9);
  assert.equal(bars[0].angle, null); // stay, at the centre
  assert.ok(Math.abs(bars[3].angle - Math.PI / 2) < 1e-12); // action 3: 90°, down the image
  assert.equal(bars[0].length, 0.15);
  assert.equal(bars[8].length, 1);
  assert.ok(Math.abs(bars[4].length - (0.15 + 0.85 * 0.5)) < 1e-12);
  assert.deepEqual(bars.filter((b) => b.taken).map((b) => b.action), [8]);
});

test("the action taken is the allowed one of highest Q, and none when nothing is allowed", () => {
  const q = [0, 5, 1, 1, 1, 1, 1, 1, 9];
  const allowed = [true, true, true, true, true, true, true, true, false];
  const bars = compassBars({ q, allowed });
  assert.deepEqual(bars.filter((b) => b.taken).map((b) => b.action), [1]);
  assert.equal(bars[8].allowed, false);
  const none = compassBars({ q, allowed: Array(9).fill(false) });
  assert.equal(none.filter((b) => b.taken).length, 0);
  assert.deepEqual(compassBars({ q: Array(9).fill(2), allowed }).map((b) => b.length), Array(9).fill(1));
});

test("no policy, a short or a non-finite one draws nothing", () => {
  assert.deepEqual(compassBars(null), []);
  assert.deepEqual(compassBars({ q: [1, 2], allowed: [true, true] }), []);
  assert.deepEqual(compassBars({ q: [NaN, 1, 1, 1, 1, 1, 1, 1, 1], allowed: Array(9).fill(true) }), []);
});
