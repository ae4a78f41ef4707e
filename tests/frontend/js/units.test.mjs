// Unit tests of the dashboard's pure modules (node --test; run by tests/frontend/test_js_units.py).
import assert from "node:assert/strict";
import test from "node:test";

import { parseCsv } from "../../../frontend/js/csv.js";
import { MAX_ZOOM, ViewTransform } from "../../../frontend/js/geometry.js";
import { frameSeqFor, indexAtOrBefore } from "../../../frontend/js/replay.js";
import { nearestIndex } from "../../../frontend/js/runs.js";
import { backoffDelay, FRAME_HEADER_BYTES, parseFrame } from "../../../frontend/js/ws.js";
import { obstaclesOf, robotOf } from "../../../frontend/js/overlay.js";
import { foreground } from "../../../frontend/js/segmentation.js";

test("fit keeps the aspect ratio and centres the frame", () => {
  const t = new ViewTransform();
  t.fit(900, 450, 2000, 2000);
  assert.equal(t.scale, 450 / 2000);
  assert.deepEqual(t.toScreen(0, 0), [225, 0]);
  assert.deepEqual(t.toScreen(2000, 2000), [675, 450]);
});

test("zoomAt keeps the frame point under the cursor, and toFrame inverts toScreen", () => {
  const t = new ViewTransform();
  t.fit(1000, 800, 2448, 2048);
  const cursor = [313, 207];
  const before = t.toFrame(...cursor);
  for (const f of [1.7, 3.1, 0.6, 5]) t.zoomAt(...cursor, f);
  t.pan(-41, 17);
  t.zoomAt(...cursor, 2);
  const [x, y] = t.toFrame(...t.toScreen(1234.5, 987.25));
  assert.ok(Math.abs(x - 1234.5) < 1e-9 && Math.abs(y - 987.25) < 1e-9);
  const t2 = new ViewTransform();
  t2.fit(1000, 800, 2448, 2048);
  t2.zoomAt(...cursor, 4);
  const after = t2.toFrame(...cursor);
  assert.ok(Math.abs(after[0] - before[0]) < 1e-9 && Math.abs(after[1] - before[1]) < 1e-9);
  t2.zoomAt(0, 0, 1e9);
  assert.equal(t2.zoom, MAX_ZOOM);
});

test("resize keeps the view centre when zoomed", () => {
  const t = new ViewTransform();
  t.fit(800, 600, 2000, 2000);
  t.zoomAt(100, 100, 3);
  const centre = t.toFrame(400, 300);
  t.resize(800, 600, 1000, 700, 2000, 2000);
  const moved = t.toFrame(500, 350);
  assert.ok(Math.abs(moved[0] - centre[0]) < 1e-9 && Math.abs(moved[1] - centre[1]) < 1e-9);
});

test("parseFrame reads the <BIdd header and the JPEG payload", async () => {
  const buf = new ArrayBuffer(FRAME_HEADER_BYTES + 3);
  const v = new DataView(buf);
  v.setUint8(0, 1);
  v.setUint32(1, 4000000001, true);
  v.setFloat64(5, 1765574400.125, true);
  v.setFloat64(13, 1765574400.5, true);
  new Uint8Array(buf, FRAME_HEADER_BYTES).set([0xff, 0xd8, 0xff]);
  const f = parseFrame(buf);
  assert.equal(f.seq, 4000000001);
  assert.equal(f.tCapture, 1765574400.125);
  assert.equal(f.tSent, 1765574400.5);
  assert.deepEqual([...new Uint8Array(await f.jpeg.arrayBuffer())], [0xff, 0xd8, 0xff]);
  v.setUint8(0, 2);
  assert.equal(parseFrame(buf), null);
});

test("backoff grows exponentially up to the cap", () => {
  assert.ok(backoffDelay(0) <= 500 && backoffDelay(0) >= 375);
  assert.ok(backoffDelay(3) >= 3000 && backoffDelay(3) <= 4000);
  assert.ok(backoffDelay(50) <= 15000);
});

test("parseCsv handles quotes, commas and CRLF", () => {
  const rows = parseCsv('seq,msg,x\r\n1,"a, ""b""",2.5\r\n2,,\n');
  assert.deepEqual(rows, [{ seq: "1", msg: 'a, "b"', x: "2.5" }, { seq: "2", msg: "", x: "" }]);
});

test("nearestIndex finds the closest sorted value", () => {
  const seqs = [10, 12, 15, 30];
  assert.deepEqual([9, 10, 11.4, 13.4, 14, 29, 99].map((v) => nearestIndex(seqs, v)), [0, 0, 1, 1, 2, 3, 3]);
});

test("robot and obstacles are read from either telemetry layout", () => {
  assert.deepEqual(robotOf({ robot: { x: 1, y: 2 } }), [1, 2]);
  assert.deepEqual(robotOf({ x: 3, y: 4 }), [3, 4]);
  assert.equal(robotOf({ x: null, y: null }), null);
  assert.deepEqual(obstaclesOf({ obstacles: [{ id: 7, center: [5, 6], radius: 9 }, { id: 8, x: 1, y: 2, r: 3 }] }),
    [{ id: 7, x: 5, y: 6, r: 9 }, { id: 8, x: 1, y: 2, r: 3 }]);
});

test("indexAtOrBefore picks the last row at or before a replay time", () => {
  const rel = [0, 0.04, 0.08, 0.2, 0.24];
  assert.deepEqual([-1, 0, 0.039, 0.04, 0.19, 0.2, 9].map((t) => indexAtOrBefore(rel, t)),
    [0, 0, 0, 1, 2, 3, 4]);
  assert.equal(indexAtOrBefore([], 1), -1);
});

test("frameSeqFor clamps telemetry seqs into the archived range", () => {
  const m = { count: 5, first_seq: 12, last_seq: 40 };
  assert.deepEqual([3, 12, 20, 40, 99].map((s) => frameSeqFor(s, m)), [12, 12, 20, 40, 40]);
  assert.equal(frameSeqFor(20, null), null);
  assert.equal(frameSeqFor(20, { count: 0 }), null);
});

test("a mask's foreground: the fraction of its pixels that are white", () => {
  const rgba = (...px) => Uint8ClampedArray.from(px.flat());
  const mask = rgba([255, 255, 255, 255], [0, 0, 0, 255], [0, 0, 0, 255], [255, 255, 255, 255]);
  assert.equal(foreground(mask), 0.5);
  assert.equal(foreground(rgba([0, 0, 0, 255], [100, 100, 100, 255])), 0); // gray is no object
  assert.ok(Number.isNaN(foreground(new Uint8ClampedArray(0))));
});
