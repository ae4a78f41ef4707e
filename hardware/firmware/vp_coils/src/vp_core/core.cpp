#include "core.h"

#include <math.h>
#include <string.h>

namespace vp {

namespace {
constexpr float kTwoPi = 6.28318530718f;
constexpr uint32_t kCrcReportUs = 100000;  // at most 10 CRC fault frames per second
constexpr uint32_t kMaxDtUs = 100000;      // cap phase steps after a stalled loop
}  // namespace

float clampf(float v, float lo, float hi) { return v < lo ? lo : (v > hi ? hi : v); }

// Exponent bits all ones = inf or NaN (bit test: float arithmetic is slow on an AVR).
bool finitef(float v) {
  uint32_t bits = 0;
  memcpy(&bits, &v, sizeof bits);
  return ((bits >> 23) & 0xFFu) != 0xFFu;
}

FieldBasis make_basis(const FieldParams& p) {
  const float ca = cosf(p.alpha), sa = sinf(p.alpha);
  const float cb = cosf(p.beta), sb = sinf(p.beta);
  FieldBasis b = {};
  b.c[0] = -p.b0 * cb * ca;
  b.c[1] = -p.b0 * cb * sa;
  b.c[2] = p.b0 * sb;
  b.s[0] = p.b0 * sa;
  b.s[1] = -p.b0 * ca;
  b.s[2] = 0.0f;
  for (int i = 0; i < kAxes; ++i) b.u[i] = p.uniform[i];
  return b;
}

void eval_basis(const FieldBasis& b, float cos_wt, float sin_wt, float out[kAxes]) {
  for (int i = 0; i < kAxes; ++i) out[i] = b.c[i] * cos_wt + b.s[i] * sin_wt + b.u[i];
}

void synth_field(const FieldParams& p, float phase, float out[kAxes]) {
  eval_basis(make_basis(p), cosf(phase), sinf(phase), out);
}

void rotate_phasor(float& c, float& s, float d) {
  float cd, sd;
  if (fabsf(d) < 0.5f) {
    const float d2 = d * d;
    cd = 1.0f - d2 * (0.5f - d2 * (1.0f / 24.0f - d2 * (1.0f / 720.0f)));
    sd = d * (1.0f - d2 * (1.0f / 6.0f - d2 * (1.0f / 120.0f - d2 * (1.0f / 5040.0f))));
  } else {
    cd = cosf(d);
    sd = sinf(d);
  }
  const float c2 = c * cd - s * sd;
  const float s2 = s * cd + c * sd;
  const float k = 1.5f - 0.5f * (c2 * c2 + s2 * s2);  // one Newton step back to |z| = 1
  c = c2 * k;
  s = s2 * k;
}

Core::Core(const Config& cfg) : cfg_(cfg) {
  for (int i = 0; i < kAxes; ++i) {
    inv_k_[i] = 1.0f / cfg.mT_per_A[i];
    duty_per_A_[i] = 255.0f / cfg.full_scale_A[i];
  }
}

void Core::begin(uint32_t now_us) {
  last_valid_us_ = now_us;
  last_tick_us_ = now_us;
  zero_outputs();
  send_ready();
}

void Core::receive(const uint8_t* data, size_t n, uint32_t now_us) {
  Packet pkt;
  for (size_t i = 0; i < n; ++i) {
    parser_.push(data[i]);
    while (parser_.next(pkt)) handle(pkt, now_us);
  }
  const uint32_t errors = parser_.crc_errors();
  if (errors != reported_crc_errors_ && now_us - last_crc_report_us_ >= kCrcReportUs) {
    reported_crc_errors_ = errors;
    last_crc_report_us_ = now_us;
    send_fault(FAULT_CRC, static_cast<uint8_t>(errors & 0xFF));
  }
}

void Core::handle(const Packet& pkt, uint32_t now_us) {
  static const uint8_t kLen[] = {0, kSetFieldLen, 0, 0, 0, 0, 0, 0};
  if (pkt.type < MSG_SET_FIELD || pkt.type > MSG_HELLO || pkt.len != kLen[pkt.type]) {
    send_fault(FAULT_BAD_FRAME, pkt.type);
    return;  // an invalid command does not feed the watchdog
  }
  last_valid_us_ = now_us;
  switch (pkt.type) {
    case MSG_SET_FIELD:
      on_set_field(pkt);
      break;
    case MSG_ZERO:
      zero_outputs();
      send_ack(pkt.type);
      break;
    case MSG_ESTOP:
      estop_ = true;
      zero_outputs();
      send_ack(pkt.type);
      break;
    case MSG_CLEAR_ESTOP:
      estop_ = false;  // outputs stay at zero until the next SET_FIELD
      send_ack(pkt.type);
      break;
    case MSG_STATUS_REQ:
      send_status(now_us);
      break;
    case MSG_HELLO:
      send_ready();
      break;
    default:  // MSG_HEARTBEAT: feeding the watchdog is all it does
      break;
  }
}

void Core::on_set_field(const Packet& pkt) {
  if (estop_) {
    send_fault(FAULT_ESTOP_LATCHED, pkt.type);
    return;
  }
  FieldParams p = {};
  const uint8_t* b = pkt.payload;
  p.alpha = get_f32(b);
  p.beta = get_f32(b + 4);
  p.freq = get_f32(b + 8);
  p.b0 = get_f32(b + 12);
  const bool uniform = (b[16] & kSetFieldUniform) != 0;
  bool finite = finitef(p.alpha) && finitef(p.beta) && finitef(p.freq) && finitef(p.b0);
  for (int i = 0; i < kAxes; ++i) {
    p.uniform[i] = uniform ? get_f32(b + 17 + 4 * i) : 0.0f;
    finite = finite && finitef(p.uniform[i]);
  }
  if (!finite) {
    zero_outputs();
    send_fault(FAULT_BAD_VALUE, pkt.type);
    return;
  }
  bool clamped = false;
  const float freq = clampf(p.freq, 0.0f, cfg_.max_freq_Hz);
  const float b0 = clampf(p.b0, 0.0f, cfg_.max_field_mT);
  clamped = freq != p.freq || b0 != p.b0;
  p.freq = freq;
  p.b0 = b0;
  const float u = sqrtf(p.uniform[0] * p.uniform[0] + p.uniform[1] * p.uniform[1] +
                        p.uniform[2] * p.uniform[2]);
  if (p.b0 + u > cfg_.max_field_mT) {
    const float scale = cfg_.max_field_mT / (p.b0 + u);
    p.b0 *= scale;
    for (float& ui : p.uniform) ui *= scale;
    clamped = true;
  }
  params_ = p;
  basis_ = make_basis(p);
  omega_us_ = kTwoPi * p.freq * 1e-6f;
  step_dt_us_ = 0;  // recompute the cached rotation step
  active_ = p.b0 > 0.0f || u > 0.0f;
  wd_tripped_ = false;
  update_outputs();
  send_ack(pkt.type);
  if (clamped) send_fault(FAULT_CLAMPED, pkt.type);
}

void Core::tick(uint32_t now_us) {
  uint32_t dt = now_us - last_tick_us_;  // the tick times themselves are monotonic
  last_tick_us_ = now_us;
  ++ticks_;
  // Signed: the wrapper may pass the scheduled tick time, slightly before a packet's time.
  const int32_t since_valid = static_cast<int32_t>(now_us - last_valid_us_);
  if (active_ && since_valid > static_cast<int32_t>(cfg_.watchdog_us)) {
    zero_outputs();
    wd_tripped_ = true;
    send_fault(FAULT_WATCHDOG, 0);
    return;
  }
  if (!active_) return;
  if (dt > kMaxDtUs) dt = kMaxDtUs;
  advance_phase(dt);
  update_outputs();
}

// The per-tick rotation (cos w dt, sin w dt) is cached: the wrapper ticks at a fixed period,
// so a tick costs four multiplications here (~20 float ops in total on an AVR).
void Core::advance_phase(uint32_t dt) {
  if (dt != step_dt_us_) {
    step_dt_us_ = dt;
    step_c_ = 1.0f;
    step_s_ = 0.0f;
    rotate_phasor(step_c_, step_s_, omega_us_ * static_cast<float>(dt));
  }
  const float c = cos_wt_ * step_c_ - sin_wt_ * step_s_;
  const float s = sin_wt_ * step_c_ + cos_wt_ * step_s_;
  cos_wt_ = c;
  sin_wt_ = s;
  if ((ticks_ & 31u) == 0) {  // rounding drift is ~1e-7 per step: renormalise now and then
    const float k = 1.5f - 0.5f * (c * c + s * s);
    cos_wt_ = c * k;
    sin_wt_ = s * k;
  }
}

void Core::hardware_estop() {
  estop_ = true;
  zero_outputs();
  send_fault(FAULT_ESTOP, 0);
}

void Core::zero_outputs() {
  active_ = false;
  params_ = FieldParams{};
  basis_ = FieldBasis{};
  omega_us_ = 0.0f;
  cos_wt_ = 1.0f;
  sin_wt_ = 0.0f;
  for (int i = 0; i < kAxes; ++i) {
    field_[i] = 0.0f;
    current_[i] = 0.0f;
    drive_[i] = Drive{0, true};
  }
}

// Field [mT] -> current [A] (clamped per axis) -> PWM duty and H-bridge direction.
void Core::update_outputs() {
  eval_basis(basis_, cos_wt_, sin_wt_, field_);
  for (int i = 0; i < kAxes; ++i) {
    float amps = field_[i] * inv_k_[i];
    const float limit = cfg_.max_current_A[i];
    if (amps > limit || amps < -limit) {
      amps = amps > 0.0f ? limit : -limit;
      field_[i] = amps * cfg_.mT_per_A[i];  // report what is really applied
    }
    current_[i] = amps;
    float duty = fabsf(amps) * duty_per_A_[i];  // [0, 255]
    if (duty > 255.0f) duty = 255.0f;
    drive_[i] = Drive{static_cast<uint8_t>(duty + 0.5f), amps >= 0.0f};
  }
}

void Core::send(uint8_t type, const uint8_t* payload, uint8_t len) {
  tx_len_ += encode_frame(type, payload, len, tx_ + tx_len_, sizeof tx_ - tx_len_);
}

void Core::send_fault(uint8_t code, uint8_t info) {
  last_fault_ = code;
  const uint8_t p[kFaultLen] = {code, info};
  send(MSG_FAULT, p, kFaultLen);
}

void Core::send_ack(uint8_t type) { send(MSG_ACK, &type, kAckLen); }

void Core::send_ready() {
  uint8_t p[kReadyLen] = {kVersion, kAxes, 0, 0, 0, 0};
  put_u16(p + 2, static_cast<uint16_t>(cfg_.watchdog_us / 1000));
  put_u16(p + 4, cfg_.tick_hz);
  send(MSG_READY, p, kReadyLen);
}

void Core::send_status(uint32_t now_us) {
  uint8_t p[kStatusLen] = {};
  p[0] = static_cast<uint8_t>((active_ ? kFlagActive : 0) | (estop_ ? kFlagEstop : 0) |
                              (wd_tripped_ ? kFlagWatchdog : 0) |
                              (cfg_.currents_sensed ? kFlagSensed : 0));
  p[1] = last_fault_;
  for (int i = 0; i < kAxes; ++i) {
    put_f32(p + 2 + 4 * i, field_[i]);
    put_f32(p + 14 + 4 * i, cfg_.currents_sensed ? sensed_[i] : NAN);
  }
  put_u16(p + 26, static_cast<uint16_t>(parser_.crc_errors() & 0xFFFF));
  put_u32(p + 28, now_us / 1000);
  send(MSG_STATUS, p, kStatusLen);
}

size_t Core::take_tx(uint8_t* out, size_t cap) {
  const size_t n = tx_len_ < cap ? tx_len_ : cap;
  memcpy(out, tx_, n);
  memmove(tx_, tx_ + n, tx_len_ - n);
  tx_len_ -= n;
  return n;
}

}  // namespace vp
