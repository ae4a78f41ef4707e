// Unit tests of the protocol starter's and the Pump panel's words (node --test; run by
// tests/frontend/test_js_units.py).
import assert from "node:assert/strict";
import test from "node:test";

import { formatOf, place, reasons } from "../../../frontend/js/protocol_start.js";
import { pumpLine } from "../../../frontend/js/pump.js";

test("a refusal's issues read as plain lines, indices from 1", () => {
  const issues = { body: { detail: [
    { loc: ["body", "text", "trials", 0, "repeats"], msg: "Input should be greater than or equal to 1" },
    { loc: ["body", "text", "frames_per_step"], msg: "Extra inputs are not permitted" },
    { loc: [], msg: "Input tag 'sped' found using _kind() does not match any of the expected tags" },
  ] } };
  assert.deepEqual(reasons(issues), [
    "trials › #1 › repeats: Input should be greater than or equal to 1",
    "frames per step: Extra inputs are not permitted",
    "Input tag 'sped' found using _kind() does not match any of the expected tags",
  ]);
  assert.equal(place(["body", "text", "robot", "at"]), "robot › at");
});

test("a refusal's one-line reasons are split, one a line", () => {
  const rig = { body: { detail: "trials[0].targets[0]: (5000, 10) is outside; flow_ul_min is set, but no pump" } };
  assert.deepEqual(reasons(rig), ["trials[0].targets[0]: (5000, 10) is outside", "flow_ul_min is set, but no pump"]);
  assert.deepEqual(reasons({ detail: "server unreachable" }), ["server unreachable"]);
});

test("the text's format is JSON for an object, else TOML", () => {
  assert.equal(formatOf('  {"name": "x"}'), "json");
  assert.equal(formatOf('name = "x"\n[[trials]]'), "toml");
});

test("the pump's line: rate, mean flow speed and link, or its fault", () => {
  const ok = { present: true, running: true, rate_ul_min: 0.54, mean_speed_um_s: 300.2, ok: true, fault: null };
  assert.equal(pumpLine(ok), "pumping · 0.54 µL/min · ū 300 µm/s · link ok");
  assert.equal(pumpLine({ ...ok, running: false, rate_ul_min: 0, mean_speed_um_s: null }), "stopped · 0.00 µL/min · link ok");
  assert.equal(pumpLine({ ...ok, ok: false, fault: "no reply" }), "pumping · 0.54 µL/min · ū 300 µm/s · fault: no reply");
  assert.equal(pumpLine({ present: false }), "no pump on this rig");
});
