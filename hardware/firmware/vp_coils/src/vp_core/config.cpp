// Defaults for the paper's rig (Table S3): 24 AWG, turns (368, 368, 260); x = medium pair
// (66 mm / 35 mm), y = large pair (84 mm / 54 mm), z = small pair (26 mm / 26 mm).
// mT/A from the on-axis Biot-Savart formula (hardware/helmholtz.py prints the same numbers).
#include "core.h"

namespace vp {

Config default_config() {
  Config c = {};
  c.mT_per_A[0] = 5.0891f;   // medium pair
  c.mT_per_A[1] = 2.9757f;   // large pair
  c.mT_per_A[2] = 12.7273f;  // small pair
  // Current at 100 % duty with a 12 V supply into the 24 AWG pairs (13.6, 14.9, 10.1 ohm).
  // Measure on the rig: coil inductance lowers the current at high rotation frequencies.
  c.full_scale_A[0] = 0.88f;
  c.full_scale_A[1] = 0.81f;
  c.full_scale_A[2] = 1.19f;
  for (int i = 0; i < kAxes; ++i) c.max_current_A[i] = 1.0f;
  c.max_field_mT = 10.0f;
  c.max_freq_Hz = 100.0f;
  c.watchdog_us = 200000;
  c.tick_hz = 1000;  // a tick costs ~0.36 ms on the Mega (make avr-bench): 36 % CPU
  c.currents_sensed = false;
  return c;
}

}  // namespace vp
