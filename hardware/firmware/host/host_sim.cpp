// Host build of the firmware core: speaks the protocol over a tty/pty (a device path, an
// inherited fd with --fd N, or stdin/stdout with "-"), ticking the core from the host's
// steady clock.  It stands in for the Arduino in tests/hardware/test_arduino_pty.py.
//
// usage: host-sim [--fd N | DEVICE | -] [--watchdog-ms MS] [--boot-delay-ms MS]
//                 [--tick-hz HZ] [--sense-currents] [--verbose]
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include "../vp_coils/src/vp_core/core.h"

namespace {

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

struct Options {
  const char* device = nullptr;
  int fd = -1;
  long watchdog_ms = 200;
  long boot_delay_ms = 0;
  long tick_hz = 0;  // 0: the firmware default (config.cpp)
  bool sense = false;
  bool verbose = false;
};

bool parse(int argc, char** argv, Options& o) {
  for (int i = 1; i < argc; ++i) {
    const char* a = argv[i];
    const bool has_value = i + 1 < argc;
    if (!strcmp(a, "--fd") && has_value) {
      o.fd = atoi(argv[++i]);
    } else if (!strcmp(a, "--watchdog-ms") && has_value) {
      o.watchdog_ms = atol(argv[++i]);
    } else if (!strcmp(a, "--boot-delay-ms") && has_value) {
      o.boot_delay_ms = atol(argv[++i]);
    } else if (!strcmp(a, "--tick-hz") && has_value) {
      o.tick_hz = atol(argv[++i]);
    } else if (!strcmp(a, "--sense-currents")) {
      o.sense = true;
    } else if (!strcmp(a, "--verbose")) {
      o.verbose = true;
    } else if (a[0] != '-' || !strcmp(a, "-")) {
      o.device = a;
    } else {
      return false;
    }
  }
  return (o.fd >= 0) != (o.device != nullptr) && o.tick_hz >= 0 && o.watchdog_ms >= 1;
}

void make_raw(int fd) {
  termios t;
  if (isatty(fd) && tcgetattr(fd, &t) == 0) {
    cfmakeraw(&t);
    tcsetattr(fd, TCSANOW, &t);
  }
}

uint32_t now_us(std::chrono::steady_clock::time_point t0) {
  const auto dt = std::chrono::steady_clock::now() - t0;
  return static_cast<uint32_t>(std::chrono::duration_cast<std::chrono::microseconds>(dt).count());
}

// Writes everything or gives up when the peer is gone (EIO on a pty whose slave is closed).
void write_all(int fd, const uint8_t* buf, size_t n) {
  while (n > 0) {
    const ssize_t w = write(fd, buf, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return;
    buf += w;
    n -= static_cast<size_t>(w);
  }
}

void sense(vp::Core& core) {
  for (int i = 0; i < vp::kAxes; ++i) core.set_sensed_current(i, core.current_A()[i]);
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  if (!parse(argc, argv, o)) {
    fprintf(stderr, "usage: host-sim [--fd N | DEVICE | -] [--watchdog-ms MS] "
                    "[--boot-delay-ms MS] [--tick-hz HZ] [--sense-currents] [--verbose]\n");
    return 2;
  }
  int in_fd = o.fd, out_fd = o.fd;
  if (o.device && !strcmp(o.device, "-")) {
    in_fd = STDIN_FILENO;
    out_fd = STDOUT_FILENO;
  } else if (o.device) {
    in_fd = out_fd = open(o.device, O_RDWR | O_NOCTTY);
    if (in_fd < 0) {
      perror(o.device);
      return 1;
    }
  }
  make_raw(in_fd);
  signal(SIGTERM, on_signal);
  signal(SIGINT, on_signal);
  signal(SIGPIPE, SIG_IGN);

  vp::Config cfg = vp::default_config();
  cfg.watchdog_us = static_cast<uint32_t>(o.watchdog_ms) * 1000u;
  if (o.tick_hz > 0) cfg.tick_hz = static_cast<uint16_t>(o.tick_hz);
  cfg.currents_sensed = o.sense;
  vp::Core core(cfg);
  std::this_thread::sleep_for(std::chrono::milliseconds(o.boot_delay_ms));  // "bootloader"
  const auto t0 = std::chrono::steady_clock::now();
  core.begin(0);

  const uint32_t period_us = 1000000u / cfg.tick_hz;
  uint32_t next_tick = 0;
  uint8_t buf[256];
  bool input_open = true;
  while (!g_stop) {
    const uint32_t now = now_us(t0);
    if (static_cast<int32_t>(now - next_tick) >= 0) {
      core.tick(next_tick);  // scheduled time, as in the .ino
      sense(core);
      next_tick += period_us;
      // A loaded host wakes late: catch up on missed ticks, unless > 100 ms behind.
      if (static_cast<int32_t>(now - next_tick) > 100000) next_tick = now;
    }
    const size_t n = core.take_tx(buf, sizeof buf);
    if (n > 0) write_all(out_fd, buf, n);
    const int32_t wait_us = static_cast<int32_t>(next_tick - now_us(t0));
    const timespec ts = {0, wait_us > 0 ? static_cast<long>(wait_us) * 1000L : 0L};
    if (!input_open) {
      nanosleep(&ts, nullptr);
      continue;
    }
    pollfd p = {in_fd, POLLIN, 0};
    if (ppoll(&p, 1, &ts, nullptr) <= 0 || !(p.revents & (POLLIN | POLLHUP))) continue;
    const ssize_t r = read(in_fd, buf, sizeof buf);
    if (r > 0) {
      sense(core);  // an ideal current sensor: the drivers track their set-points exactly
      core.receive(buf, static_cast<size_t>(r), now_us(t0));
    } else if (r == 0 && in_fd == STDIN_FILENO) {
      input_open = false;  // stdin EOF: keep ticking so the watchdog still fires
    } else if (r < 0 && errno != EAGAIN && errno != EINTR && errno != EIO) {
      perror("read");
      break;
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(2));  // EIO: no host attached
    }
    if (o.verbose) {
      fprintf(stderr, "t=%u active=%d estop=%d wd=%d crc=%u\n", now_us(t0), core.active(),
              core.estop_latched(), core.watchdog_tripped(), core.parser().crc_errors());
    }
  }
  fprintf(stderr, "host-sim: %u ticks in %.3f s (%.0f Hz)\n", core.ticks(), now_us(t0) * 1e-6,
          core.ticks() / (now_us(t0) * 1e-6 + 1e-9));
  return 0;
}
