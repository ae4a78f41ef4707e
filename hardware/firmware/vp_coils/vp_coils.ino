// Vascular Parkour coil controller for an Arduino Mega 2560 with three H-bridge drivers.
// Thin wrapper: all logic (protocol, watchdog, E-stop, synthesis, clamping, PWM mapping) lives
// in the portable core under src/vp_core, which is unit-tested on the host (make test).
// Pin map and wiring: ../README.md.
#include "src/vp_core/core.h"

namespace {

// Per channel: PWM (enable) pin and the two H-bridge direction inputs.
struct BridgePins {
  uint8_t pwm;
  uint8_t in1;
  uint8_t in2;
};

// Timer 3 drives pins 2, 3, 5 (OC3B, OC3C, OC3A): one timer, one PWM frequency for all three.
const BridgePins kBridges[vp::kAxes] = {
    {2, 22, 23},  // channel 0: medium pair (x)
    {3, 24, 25},  // channel 1: large pair (y)
    {5, 26, 27},  // channel 2: small pair (z)
};
const uint8_t kEstopPin = 18;   // normally-closed mushroom button to GND (INT3)
const uint8_t kStatusLed = 13;  // on while a field is applied

vp::Core core(vp::default_config());
uint32_t next_tick_us = 0;
uint32_t tick_period_us = 0;
uint8_t tx_buf[64];

void write_outputs() {
  for (int i = 0; i < vp::kAxes; ++i) {
    const vp::Drive d = core.drive(i);
    digitalWrite(kBridges[i].in1, d.pwm > 0 && d.forward ? HIGH : LOW);
    digitalWrite(kBridges[i].in2, d.pwm > 0 && !d.forward ? HIGH : LOW);
    analogWrite(kBridges[i].pwm, d.pwm);
  }
  digitalWrite(kStatusLed, core.active() ? HIGH : LOW);
}

}  // namespace

void setup() {
  for (const BridgePins& b : kBridges) {
    pinMode(b.pwm, OUTPUT);
    pinMode(b.in1, OUTPUT);
    pinMode(b.in2, OUTPUT);
    analogWrite(b.pwm, 0);
  }
  pinMode(kStatusLed, OUTPUT);
  pinMode(kEstopPin, INPUT_PULLUP);
  // Timer 3 prescaler 1: phase-correct 8-bit PWM at 31.4 kHz, above hearing and far above the
  // rotation frequency (analogWrite keeps working on pins 2, 3, 5).
  TCCR3B = (TCCR3B & 0b11111000) | 0x01;
  Serial.begin(115200);
  tick_period_us = 1000000UL / vp::default_config().tick_hz;
  next_tick_us = micros();
  core.begin(next_tick_us);
}

void loop() {
  const uint32_t now = micros();
  uint8_t rx[32];
  size_t n = 0;
  while (n < sizeof rx && Serial.available() > 0) rx[n++] = static_cast<uint8_t>(Serial.read());
  if (n > 0) core.receive(rx, n, now);
  if (digitalRead(kEstopPin) == HIGH && !core.estop_latched()) core.hardware_estop();  // open
  if (static_cast<int32_t>(now - next_tick_us) >= 0) {
    core.tick(next_tick_us);  // the scheduled time: a constant dt keeps the phase step cached
    write_outputs();
    next_tick_us += tick_period_us;
    // More than a whole period behind: skip the missed ticks instead of bursting.
    if (static_cast<int32_t>(now - next_tick_us) > static_cast<int32_t>(tick_period_us)) {
      next_tick_us = now;
    }
  }
  // Never block in Serial.write: send only what fits in the UART buffer right now.
  size_t room = static_cast<size_t>(Serial.availableForWrite());
  if (room > sizeof tx_buf) room = sizeof tx_buf;
  const size_t m = core.take_tx(tx_buf, room);
  if (m > 0) Serial.write(tx_buf, m);
}
