// Host unit tests of the firmware core: parsing, CRC errors, garbage bytes, watchdog under a
// simulated clock, E-stop latching, synthesis values, clamping and PWM mapping.
#include <string.h>

#include "../vp_coils/src/vp_core/core.h"
#include "harness.h"

using namespace vp;

namespace {

constexpr float kPi = 3.14159265358979f;

struct Frames {
  uint8_t bytes[512];
  size_t n = 0;
  void add(uint8_t type, const uint8_t* payload = nullptr, uint8_t len = 0) {
    n += encode_frame(type, payload, len, bytes + n, sizeof bytes - n);
  }
};

size_t set_field_payload(uint8_t* p, float alpha, float beta, float freq, float b0,
                         const float* uniform = nullptr) {
  put_f32(p, alpha);
  put_f32(p + 4, beta);
  put_f32(p + 8, freq);
  put_f32(p + 12, b0);
  p[16] = uniform ? kSetFieldUniform : 0;
  for (int i = 0; i < 3; ++i) put_f32(p + 17 + 4 * i, uniform ? uniform[i] : 0.0f);
  return kSetFieldLen;
}

// Decodes everything the core transmitted; returns the number of frames of `type`.
int count_tx(Core& core, uint8_t type, Packet* last = nullptr) {
  uint8_t buf[512];
  const size_t n = core.take_tx(buf, sizeof buf);
  Parser p;
  Packet pkt;
  int count = 0;
  for (size_t i = 0; i < n; ++i) {
    p.push(buf[i]);
    while (p.next(pkt)) {
      if (pkt.type == type) {
        ++count;
        if (last) *last = pkt;
      }
    }
  }
  return count;
}

void send_set_field(Core& core, uint32_t now, float alpha, float beta, float freq, float b0) {
  uint8_t payload[kSetFieldLen];
  Frames f;
  f.add(MSG_SET_FIELD, payload, static_cast<uint8_t>(set_field_payload(payload, alpha, beta,
                                                                         freq, b0)));
  core.receive(f.bytes, f.n, now);
}

void send_simple(Core& core, uint32_t now, uint8_t type) {
  Frames f;
  f.add(type);
  core.receive(f.bytes, f.n, now);
}

float norm3(const float* v) { return sqrtf(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

}  // namespace

TEST(crc_matches_ccitt_false_check_value) {
  const uint8_t msg[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  CHECK(crc16_ccitt_false(msg, sizeof msg) == 0x29B1);
}

TEST(parser_round_trips_frames) {
  Frames f;
  const uint8_t payload[] = {1, 2, 3, 250};
  f.add(MSG_FAULT, payload, 4);
  f.add(MSG_HEARTBEAT);
  Parser p;
  Packet pkt;
  int got = 0;
  for (size_t i = 0; i < f.n; ++i) {
    p.push(f.bytes[i]);
    while (p.next(pkt)) {
      if (got == 0) {
        CHECK(pkt.type == MSG_FAULT && pkt.len == 4 && memcmp(pkt.payload, payload, 4) == 0);
      } else {
        CHECK(pkt.type == MSG_HEARTBEAT && pkt.len == 0);
      }
      ++got;
    }
  }
  CHECK(got == 2);
  CHECK(p.crc_errors() == 0 && p.garbage_bytes() == 0);
}

TEST(parser_rejects_crc_errors_and_resyncs) {
  Frames f;
  f.add(MSG_ZERO);
  f.bytes[f.n - 1] ^= 0x40;  // corrupt the CRC of the first frame
  f.add(MSG_HEARTBEAT);
  Parser p;
  Packet pkt;
  int got = 0;
  for (size_t i = 0; i < f.n; ++i) {
    p.push(f.bytes[i]);
    while (p.next(pkt)) {
      CHECK(pkt.type == MSG_HEARTBEAT);
      ++got;
    }
  }
  CHECK(got == 1);
  CHECK(p.crc_errors() == 1);
}

TEST(parser_survives_garbage_including_false_start_bytes) {
  uint8_t noise[300];
  uint32_t x = 12345;
  for (uint8_t& b : noise) {
    x = x * 1103515245u + 12345u;
    b = static_cast<uint8_t>(x >> 16);
  }
  noise[10] = kStart;  // a false start with a plausible header
  noise[11] = kVersion;
  noise[12] = MSG_ZERO;
  noise[13] = 3;
  Frames f;
  memcpy(f.bytes, noise, sizeof noise);
  f.n = sizeof noise;
  f.add(MSG_STATUS_REQ);
  Parser p;
  Packet pkt;
  int status = 0;
  for (size_t i = 0; i < f.n; ++i) {
    p.push(f.bytes[i]);
    while (p.next(pkt)) status += pkt.type == MSG_STATUS_REQ ? 1 : 0;
  }
  CHECK(status == 1);
  CHECK(p.garbage_bytes() > 0);
}

TEST(core_sends_ready_banner) {
  Core core(default_config());
  core.begin(0);
  Packet pkt;
  CHECK(count_tx(core, MSG_READY, &pkt) == 1);
  CHECK(pkt.payload[0] == kVersion && pkt.payload[1] == 3);
  CHECK(get_u16(pkt.payload + 2) == 200);
  CHECK(get_u16(pkt.payload + 4) >= 1000);
}

TEST(synthesis_matches_eq_b_original) {
  FieldParams p = {};
  p.alpha = 35.0f * kPi / 180.0f;
  p.beta = 25.0f * kPi / 180.0f;
  p.b0 = 2.0f;
  float b[3];
  synth_field(p, 0.0f, b);  // t = 0: B = B0 (-cb ca, -cb sa, sb)
  CHECK_NEAR(b[0], -2.0 * cos(25 * kPi / 180) * cos(35 * kPi / 180), 1e-5);
  CHECK_NEAR(b[1], -2.0 * cos(25 * kPi / 180) * sin(35 * kPi / 180), 1e-5);
  CHECK_NEAR(b[2], 2.0 * sin(25 * kPi / 180), 1e-5);
  synth_field(p, kPi / 2, b);  // quarter turn: B = B0 (sa, -ca, 0)
  CHECK_NEAR(b[0], 2.0 * sin(35 * kPi / 180), 1e-5);
  CHECK_NEAR(b[1], -2.0 * cos(35 * kPi / 180), 1e-5);
  CHECK_NEAR(b[2], 0.0, 1e-5);
  const float n[3] = {cosf(p.alpha) * sinf(p.beta), sinf(p.alpha) * sinf(p.beta), cosf(p.beta)};
  for (int k = 0; k < 64; ++k) {
    synth_field(p, 0.1f * static_cast<float>(k), b);
    CHECK_NEAR(norm3(b), 2.0, 1e-5);
    CHECK_NEAR(b[0] * n[0] + b[1] * n[1] + b[2] * n[2], 0.0, 1e-5);
  }
}

TEST(core_synthesises_rotation_at_the_commanded_frequency) {
  Config cfg = default_config();
  Core core(cfg);
  core.begin(0);
  send_set_field(core, 0, 0.0f, kPi / 2, 10.0f, 1.0f);  // planar rolling, 10 Hz, 1 mT
  CHECK(core.active());
  CHECK_NEAR(core.field_mT()[2], 1.0, 1e-4);            // t = 0: B = (0, 0, B0)
  uint32_t t = 0;
  for (int k = 0; k < 50; ++k) {                         // 25 ms at 2 kHz = quarter period
    t += 500;
    send_simple(core, t, MSG_HEARTBEAT);
    core.tick(t);
  }
  CHECK_NEAR(core.field_mT()[0], 0.0, 1e-3);             // sin(alpha) = 0
  CHECK_NEAR(core.field_mT()[1], -1.0, 1e-3);            // -cos(alpha) sin(wt)
  CHECK_NEAR(core.field_mT()[2], 0.0, 1e-3);
  CHECK_NEAR(core.current_A()[1], -1.0 / cfg.mT_per_A[1], 1e-4);
  CHECK(core.drive(1).forward == false);
  CHECK(core.drive(1).pwm == static_cast<uint8_t>(lroundf(
                                 1.0f / cfg.mT_per_A[1] / cfg.full_scale_A[1] * 255.0f)));
  CHECK(core.ticks() == 50);
}

TEST(watchdog_zeroes_after_200ms_without_valid_packets) {
  Core core(default_config());
  core.begin(0);
  send_set_field(core, 0, 0.3f, kPi / 2, 20.0f, 2.0f);
  (void)count_tx(core, 0);
  uint32_t t = 0;
  for (; t <= 200000; t += 1000) core.tick(t);  // exactly 200 ms: still running
  CHECK(core.active());
  CHECK(count_tx(core, MSG_FAULT) == 0);
  core.tick(200500);
  CHECK(!core.active() && core.watchdog_tripped());
  CHECK(norm3(core.field_mT()) == 0.0f && core.drive(0).pwm == 0 && core.drive(2).pwm == 0);
  Packet pkt;
  CHECK(count_tx(core, MSG_FAULT, &pkt) == 1 && pkt.payload[0] == FAULT_WATCHDOG);
  core.tick(400000);                                     // no repeated fault frames
  CHECK(count_tx(core, MSG_FAULT) == 0);
  send_simple(core, 410000, MSG_HEARTBEAT);              // heartbeats do not restart the field
  core.tick(410500);
  CHECK(!core.active());
}

TEST(heartbeats_keep_the_watchdog_fed) {
  Core core(default_config());
  core.begin(0);
  send_set_field(core, 0, 0.3f, kPi / 2, 20.0f, 2.0f);
  for (uint32_t t = 0; t < 2000000; t += 500) {
    if (t % 100000 == 0) send_simple(core, t, MSG_HEARTBEAT);
    core.tick(t);
  }
  CHECK(core.active() && !core.watchdog_tripped());
}

TEST(crc_errors_do_not_feed_the_watchdog) {
  Core core(default_config());
  core.begin(0);
  send_set_field(core, 0, 0.3f, kPi / 2, 20.0f, 2.0f);
  for (uint32_t t = 50000; t < 300000; t += 50000) {
    Frames f;
    f.add(MSG_HEARTBEAT);
    f.bytes[f.n - 2] ^= 0x01;
    core.receive(f.bytes, f.n, t);
    core.tick(t);
  }
  CHECK(!core.active() && core.watchdog_tripped());
  CHECK(core.parser().crc_errors() == 5);
}

TEST(estop_latches_until_clear_estop) {
  Core core(default_config());
  core.begin(0);
  send_set_field(core, 0, 0.3f, kPi / 2, 20.0f, 2.0f);
  send_simple(core, 1000, MSG_ESTOP);
  CHECK(core.estop_latched() && !core.active());
  (void)count_tx(core, 0);
  send_set_field(core, 2000, 0.3f, kPi / 2, 20.0f, 2.0f);
  Packet pkt;
  CHECK(count_tx(core, MSG_FAULT, &pkt) == 1 && pkt.payload[0] == FAULT_ESTOP_LATCHED);
  CHECK(!core.active());
  send_simple(core, 3000, MSG_ZERO);                     // ZERO does not release it either
  send_simple(core, 3000, MSG_HEARTBEAT);
  send_set_field(core, 4000, 0.3f, kPi / 2, 20.0f, 2.0f);
  CHECK(core.estop_latched() && !core.active());
  send_simple(core, 5000, MSG_CLEAR_ESTOP);
  CHECK(!core.estop_latched() && !core.active());        // cleared, but still at zero
  send_set_field(core, 6000, 0.3f, kPi / 2, 20.0f, 2.0f);
  CHECK(core.active());
  core.hardware_estop();
  CHECK(core.estop_latched() && !core.active());
}

TEST(clamps_amplitude_frequency_and_current) {
  Config cfg = default_config();
  Core core(cfg);
  core.begin(0);
  (void)count_tx(core, 0);
  send_set_field(core, 0, 0.0f, kPi / 2, 500.0f, 50.0f);  // z pair: 10 mT needs 0.79 A
  Packet pkt;
  CHECK(count_tx(core, MSG_FAULT, &pkt) == 1 && pkt.payload[0] == FAULT_CLAMPED);
  CHECK_NEAR(core.field_mT()[2], cfg.max_field_mT, 1e-4);
  send_set_field(core, 0, 0.0f, 0.0f, 1.0f, 9.0f);       // beta = 0: all along -x at t = 0
  CHECK_NEAR(core.current_A()[0], -cfg.max_current_A[0], 1e-6);  // 9 mT needs 1.77 A on x
  CHECK_NEAR(core.field_mT()[0], -cfg.max_current_A[0] * cfg.mT_per_A[0], 1e-4);
}

TEST(non_finite_values_are_rejected) {
  Core core(default_config());
  core.begin(0);
  send_set_field(core, 0, 0.3f, kPi / 2, 20.0f, 2.0f);
  (void)count_tx(core, 0);
  send_set_field(core, 1000, NAN, kPi / 2, 20.0f, 2.0f);
  Packet pkt;
  CHECK(count_tx(core, MSG_FAULT, &pkt) == 1 && pkt.payload[0] == FAULT_BAD_VALUE);
  CHECK(!core.active());
}

TEST(unknown_types_and_bad_lengths_are_faults) {
  Core core(default_config());
  core.begin(0);
  (void)count_tx(core, 0);
  Frames f;
  f.add(0x42);
  const uint8_t short_payload[3] = {1, 2, 3};
  f.add(MSG_SET_FIELD, short_payload, 3);
  core.receive(f.bytes, f.n, 0);
  CHECK(count_tx(core, MSG_FAULT) == 2);
  CHECK(!core.active());
}

TEST(status_reports_state_and_applied_field) {
  Core core(default_config());
  core.begin(0);
  send_set_field(core, 0, 0.0f, kPi / 2, 5.0f, 1.5f);
  (void)count_tx(core, 0);
  send_simple(core, 1000, MSG_STATUS_REQ);
  Packet pkt;
  CHECK(count_tx(core, MSG_STATUS, &pkt) == 1);
  CHECK(pkt.len == kStatusLen && (pkt.payload[0] & kFlagActive));
  CHECK_NEAR(get_f32(pkt.payload + 2 + 8), 1.5, 1e-5);
  CHECK(isnan(get_f32(pkt.payload + 14)));               // currents not sensed by default
}

TEST(phasor_rotation_is_accurate_for_small_and_large_steps) {
  const float steps[] = {0.0f, 0.01f, 0.2199f, 0.49f, 0.51f, 2.0f, -0.3f};
  for (float d : steps) {
    float c = 1.0f, s = 0.0f;
    rotate_phasor(c, s, d);
    CHECK_NEAR(c, cos(d), 2e-6);
    CHECK_NEAR(s, sin(d), 2e-6);
  }
}

TEST(synthesis_keeps_phase_over_ten_seconds_at_1khz) {
  Core core(default_config());
  core.begin(0);
  send_set_field(core, 0, 0.0f, kPi / 2, 35.0f, 1.0f);  // B = (0, -sin wt, cos wt)
  uint32_t t = 0;
  float worst = 0.0f;
  for (int k = 1; k <= 10000; ++k) {
    t += 1000;
    if (k % 100 == 0) send_simple(core, t, MSG_HEARTBEAT);
    core.tick(t);
    const double wt = 2.0 * 3.14159265358979 * 35.0 * t * 1e-6;
    const float err = fabsf(core.field_mT()[2] - static_cast<float>(cos(wt))) +
                      fabsf(core.field_mT()[1] + static_cast<float>(sin(wt)));
    if (err > worst) worst = err;
  }
  CHECK(core.active());
  CHECK_NEAR(norm3(core.field_mT()), 1.0, 1e-4);
  CHECK(worst < 2e-3);  // 350 turns without drift
}

TEST(packets_stamped_after_the_scheduled_tick_do_not_trip_the_watchdog) {
  Core core(default_config());
  core.begin(0);
  send_set_field(core, 0, 0.0f, kPi / 2, 10.0f, 1.0f);
  send_simple(core, 150300, MSG_HEARTBEAT);  // arrives 300 us after the tick it precedes
  core.tick(150000);
  CHECK(core.active() && !core.watchdog_tripped());
  core.tick(350301);
  CHECK(!core.active() && core.watchdog_tripped());
}

int main() { return harness::run_all(); }
