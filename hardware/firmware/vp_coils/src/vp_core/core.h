// Coil controller core: watchdog, latched E-stop, rotating-field synthesis (paper Eq. S14,
// eq:B_original), clamping and PWM/H-bridge mapping for three Helmholtz pairs.
// Hardware-free: the .ino wrapper and the host simulator feed it bytes and a clock [us].
#pragma once
#include <stddef.h>
#include <stdint.h>

#include "protocol.h"

namespace vp {

constexpr int kAxes = 3;

struct Config {
  float mT_per_A[kAxes];       // centre field per ampere of each pair [mT/A] (x, y, z)
  float max_current_A[kAxes];  // hard per-axis current limit [A]
  float full_scale_A[kAxes];   // current at 100 % PWM duty (supply voltage / coil R) [A]
  float max_field_mT;          // limit on |B| = B0 + |B_uniform| [mT]
  float max_freq_Hz;           // rotation frequency limit [Hz]
  uint32_t watchdog_us;        // zero all coils when no valid packet arrives for this long
  uint16_t tick_hz;            // synthesis rate the wrapper promises to call tick() at [Hz]
  bool currents_sensed;        // report current_A() as measured in STATUS
};

// Defaults for the paper's rig (Table S3), see config.cpp.
Config default_config();

struct FieldParams {
  float alpha;  // rotation-axis azimuth [rad]
  float beta;   // rotation-axis tilt from +z [rad]
  float freq;   // rotation frequency [Hz]
  float b0;     // amplitude [mT]
  float uniform[kAxes];  // static offset field [mT]
};

// eq:B_original as B(phase) = C cos(phase) + S sin(phase) + U: the angle terms are evaluated
// once per SET_FIELD, so a synthesis tick costs one sinf and one cosf.
struct FieldBasis {
  float c[kAxes];  // B0 (-cosb cosa, -cosb sina, sinb) [mT]
  float s[kAxes];  // B0 (sina, -cosa, 0) [mT]
  float u[kAxes];  // uniform offset [mT]
};
FieldBasis make_basis(const FieldParams& p);
void eval_basis(const FieldBasis& b, float cos_wt, float sin_wt, float out[kAxes]);

// Advances the unit phasor (cos wt, sin wt) by d [rad]: a short Taylor series for the small
// per-tick steps (|d| < 0.5 rad: error < 2e-6), sinf/cosf otherwise, then renormalises.
void rotate_phasor(float& c, float& s, float d);

// B(phase) [mT] from eq:B_original plus the uniform offset.
void synth_field(const FieldParams& p, float phase, float out[kAxes]);

struct Drive {
  uint8_t pwm;   // 0..255 duty
  bool forward;  // H-bridge direction
};

class Core {
 public:
  explicit Core(const Config& cfg);
  void begin(uint32_t now_us);  // queues the READY banner
  void receive(const uint8_t* data, size_t n, uint32_t now_us);
  void tick(uint32_t now_us);   // watchdog + synthesis; call at cfg.tick_hz
  void hardware_estop();        // physical E-stop input: latch and report
  size_t take_tx(uint8_t* out, size_t cap);

  bool estop_latched() const { return estop_; }
  bool active() const { return active_; }
  bool watchdog_tripped() const { return wd_tripped_; }
  const float* field_mT() const { return field_; }
  const float* current_A() const { return current_; }
  Drive drive(int axis) const { return drive_[axis]; }
  const Parser& parser() const { return parser_; }
  uint32_t ticks() const { return ticks_; }
  void set_sensed_current(int axis, float amps) { sensed_[axis] = amps; }

 private:
  void handle(const Packet& pkt, uint32_t now_us);
  void on_set_field(const Packet& pkt);
  void zero_outputs();
  void advance_phase(uint32_t dt);
  void update_outputs();
  void send(uint8_t type, const uint8_t* payload, uint8_t len);
  void send_fault(uint8_t code, uint8_t info);
  void send_ack(uint8_t type);
  void send_status(uint32_t now_us);
  void send_ready();

  Config cfg_;
  Parser parser_;
  FieldParams params_ = {};
  FieldBasis basis_ = {};
  float inv_k_[kAxes] = {};   // 1 / (mT/A)
  float duty_per_A_[kAxes] = {};  // 255 / full-scale current
  uint32_t step_dt_us_ = 0;       // dt of the cached rotation step
  float step_c_ = 1.0f;
  float step_s_ = 0.0f;
  float omega_us_ = 0.0f;  // angular frequency [rad/us]
  float cos_wt_ = 1.0f;  // phasor of the rotation phase wt
  float sin_wt_ = 0.0f;
  float field_[kAxes] = {};
  float current_[kAxes] = {};
  float sensed_[kAxes] = {};
  Drive drive_[kAxes] = {};
  bool active_ = false;
  bool estop_ = false;
  bool wd_tripped_ = false;
  uint8_t last_fault_ = FAULT_NONE;
  uint32_t last_valid_us_ = 0;
  uint32_t last_tick_us_ = 0;
  uint32_t last_crc_report_us_ = 0;
  uint32_t reported_crc_errors_ = 0;
  uint32_t ticks_ = 0;
  uint8_t tx_[192] = {};
  size_t tx_len_ = 0;
};

// Saturating helpers shared with the tests.
float clampf(float v, float lo, float hi);
bool finitef(float v);

}  // namespace vp
