// Unit tests of the speed-model wizard's pure helpers (node --test; run by test_js_units.py).
import assert from "node:assert/strict";
import test from "node:test";

import { modelSpeed, speedColumns, sweepBody } from "../../../frontend/js/speed.js";

const FIG_8D = { kappa: 130 / (2 * Math.PI * 5 * 60), step_out_hz: 60, radius_um: 5 };

test("modelSpeed is κ·2πR·f below the step-out and the Adler branch above it", () => {
  assert.ok(Math.abs(modelSpeed(FIG_8D, 60) - 130) < 1e-9); // Fig. 8D's top speed
  assert.ok(Math.abs(modelSpeed(FIG_8D, 30) - 65) < 1e-9);
  const f = 80;
  const adler = FIG_8D.kappa * 2 * Math.PI * 5 * (f - Math.sqrt(f * f - 3600));
  assert.ok(Math.abs(modelSpeed(FIG_8D, f) - adler) < 1e-9);
  assert.ok(modelSpeed(FIG_8D, 80) < modelSpeed(FIG_8D, 60)); // it falls past step-out
});

test("sweepBody parses the form and refuses fewer than 3 positive frequencies", () => {
  assert.deepEqual(sweepBody(" 10, 20 ,30,", "5", "12.4"),
    { frequencies_hz: [10, 20, 30], amplitude_mt: 5, frames: 12 });
  for (const bad of ["10,20", "10,x,30", "0,10,20", ""]) {
    assert.throws(() => sweepBody(bad, 5, 10), /3 or more positive frequencies/);
  }
});

test("speedColumns puts the samples on a 1 Hz grid with the fit and Fig. 8D", () => {
  const doc = { frequencies_hz: [10, 25.5, 40], radius_um: 5, reference: FIG_8D, model: null,
    samples: [{ frequency_hz: 10, speed_um_s: 20 }, { frequency_hz: 25.5, speed_um_s: 50 }],
    fit: { kappa: FIG_8D.kappa, step_out_hz: 60 } };
  const [x, measured, fit, ref] = speedColumns(doc);
  assert.equal(x.length, 102); // 0…100 Hz and the 25.5 Hz sample
  assert.equal(measured[x.indexOf(10)], 20);
  assert.equal(measured[x.indexOf(25.5)], 50);
  assert.equal(measured.filter((v) => v !== null).length, 2);
  assert.ok(Math.abs(fit[x.indexOf(60)] - 130) < 1e-9 && Math.abs(ref[x.indexOf(30)] - 65) < 1e-9);
  const none = speedColumns({ ...doc, fit: null });
  assert.ok(none[2].every((v) => v === null)); // no fit and no model in use: no fit line
});
