// Unit tests of the Protocol panel's words (node --test; run by tests/frontend/test_js_units.py).
import assert from "node:assert/strict";
import test from "node:test";

import { isOlder, where } from "../../../frontend/js/protocols.js";

const progress = (current, state = "running") => ({ state, current, done: 6, n_repeats: 15, n_trials: 3 });
const spec = { trials: [{ repeats: 5 }, { repeats: 4 }, { repeats: 6 }] };

test("the panel says trial k of n and the repeat, from 1, with the trial's repeats", () => {
  const cur = { trial: 1, repeat: 2, attempt: 0 };
  assert.equal(where(progress(cur), spec), "trial 2 of 3 · repeat 3 of 4");
  assert.equal(where(progress(cur)), "trial 2 of 3 · repeat 3"); // before the spec arrived
  assert.equal(where(progress({ ...cur, attempt: 1 }), spec), "trial 2 of 3 · repeat 3 of 4 (retry 1)");
});

test("before the first repeat and once ended the panel says so", () => {
  assert.equal(where(progress(null)), "starting");
  assert.equal(where(progress(null, "aborted")), "6 of 15 repeats done");
});

test("a steering answer older than the pushed end of the protocol is ignored", () => {
  const at = (state, n, id = 1) => ({ id, state, attempts: Array(n).fill({}) });
  assert.equal(isOlder(at("running", 2), at("aborted", 3)), true);
  assert.equal(isOlder(at("running", 3), at("aborted", 3)), true);
  assert.equal(isOlder(at("aborted", 3), at("running", 3)), false);
  assert.equal(isOlder(at("running", 3), at("running", 2)), false);
  assert.equal(isOlder(at("running", 0, 2), at("aborted", 3)), false); // another protocol
  assert.equal(isOlder(at("running", 0), null), false);
});

test("a characterisation says step k of n and what the step sets", () => {
  const sweep = (current, state = "running") => ({ ...progress(current, state), kind: "speed", n_repeats: 8 });
  assert.equal(where(sweep({ trial: 0, repeat: 2, attempt: 0, label: "30 Hz" })), "step 3 of 8 · 30 Hz");
  assert.equal(where(sweep({ trial: 0, repeat: 0, attempt: 0, label: null })), "step 1 of 8");
  assert.equal(where(sweep(null, "completed")), "6 of 8 steps done");
});
