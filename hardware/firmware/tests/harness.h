// A tiny self-written assert harness: TEST(name) registers a test, CHECK* record failures.
#pragma once
#include <math.h>
#include <stdio.h>

namespace harness {
using Fn = void (*)();
struct Test {
  const char* name;
  Fn fn;
};
inline Test g_tests[128];
inline int g_count = 0;
inline int g_failures = 0;
inline bool add(const char* name, Fn fn) {
  g_tests[g_count++] = Test{name, fn};
  return true;
}
inline int run_all() {
  for (int i = 0; i < g_count; ++i) {
    const int before = g_failures;
    g_tests[i].fn();
    printf("%s %s\n", g_failures == before ? "PASS" : "FAIL", g_tests[i].name);
  }
  printf("%d tests, %d failed checks\n", g_count, g_failures);
  return g_failures == 0 ? 0 : 1;
}
}  // namespace harness

#define TEST(name)                                               \
  static void name();                                            \
  static const bool name##_registered = harness::add(#name, name); \
  static void name()

#define CHECK(cond)                                                   \
  do {                                                                \
    if (!(cond)) {                                                    \
      ++harness::g_failures;                                          \
      printf("  %s:%d: CHECK(%s) failed\n", __FILE__, __LINE__, #cond); \
    }                                                                 \
  } while (0)

#define CHECK_NEAR(a, b, tol)                                                             \
  do {                                                                                    \
    const double va_ = (a), vb_ = (b);                                                    \
    if (!(fabs(va_ - vb_) <= (tol))) {                                                    \
      ++harness::g_failures;                                                              \
      printf("  %s:%d: %s = %g, expected %g +- %g\n", __FILE__, __LINE__, #a, va_, vb_, \
             (double)(tol));                                                              \
    }                                                                                     \
  } while (0)
