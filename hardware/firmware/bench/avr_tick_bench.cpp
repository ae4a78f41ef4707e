// Cycle count of Core::tick() on an ATmega2560 at 16 MHz (run under simavr: make avr-bench).
// Timer 1 counts CPU cycles (prescaler 1); overflows are counted in its ISR.
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <stdio.h>

#include "../vp_coils/src/vp_core/core.h"

static volatile uint16_t g_overflows = 0;
ISR(TIMER1_OVF_vect) { ++g_overflows; }

static int uart_putchar(char c, FILE*) {
  while (!(UCSR0A & (1 << UDRE0))) {
  }
  UDR0 = static_cast<uint8_t>(c);
  return 0;
}
static FILE g_out;

static uint32_t cycles() {
  uint8_t s = SREG;
  cli();
  uint16_t lo = TCNT1;
  uint32_t hi = g_overflows;
  if ((TIFR1 & (1 << TOV1)) && lo < 0x8000) ++hi;
  SREG = s;
  return (hi << 16) | lo;
}

int main() {
  fdev_setup_stream(&g_out, uart_putchar, nullptr, _FDEV_SETUP_WRITE);
  stdout = &g_out;
  UCSR0B = (1 << TXEN0);
  TCCR1A = 0;
  TCCR1B = (1 << CS10);
  TIMSK1 = (1 << TOIE1);
  sei();

  vp::Core core(vp::default_config());
  core.begin(0);
  uint8_t payload[vp::kSetFieldLen] = {};
  vp::put_f32(payload, 0.7f);
  vp::put_f32(payload + 4, 1.5707963f);
  vp::put_f32(payload + 8, 35.0f);
  vp::put_f32(payload + 12, 2.0f);
  uint8_t frame[vp::kMaxFrame];
  const size_t n = vp::encode_frame(vp::MSG_SET_FIELD, payload, vp::kSetFieldLen, frame,
                                    sizeof frame);
  uint8_t sink[64];
  const uint32_t r0 = cycles();
  core.receive(frame, n, 0);
  const uint32_t r1 = cycles();
  const int kTicks = 200;
  uint32_t worst = 0;
  const uint32_t t0 = cycles();
  for (int i = 1; i <= kTicks; ++i) {
    const uint32_t a = cycles();
    core.tick(static_cast<uint32_t>(i) * 500u);
    const uint32_t d = cycles() - a;
    if (d > worst) worst = d;
    while (core.take_tx(sink, sizeof sink) > 0) {
    }
  }
  const uint32_t per_tick = (cycles() - t0) / kTicks;
  printf("receive(SET_FIELD): %lu cycles\n", static_cast<unsigned long>(r1 - r0));
  printf("tick: mean %lu cycles = %lu us, worst %lu us at 16 MHz; max rate %lu Hz\n",
         static_cast<unsigned long>(per_tick), static_cast<unsigned long>(per_tick / 16),
         static_cast<unsigned long>(worst / 16),
         static_cast<unsigned long>(16000000UL / per_tick));
  printf("active=%d\n", core.active() ? 1 : 0);
  cli();
  sleep_mode();
  return 0;
}
