#pragma once
// Whether this test binary was built under a sanitizer (tools/sanitize). The
// simulated cell runs in real time, so a figure judged on it (picks per minute,
// success rate over minutes of belt) is a figure of the optimised build: under
// ASan or TSan the long figure runs are skipped, and the shorter end-to-end runs
// (a cleared table, the two-process cell, every fault path) still drive the whole
// loop under the sanitizer.
namespace softpick::testing {

constexpr bool sanitized_build() {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  return true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
  return true;
#else
  return false;
#endif
#else
  return false;
#endif
}

#define SOFTPICK_SKIP_FIGURE_UNDER_SANITIZER()                                                              \
  do {                                                                                                      \
    if (::softpick::testing::sanitized_build())                                                             \
      GTEST_SKIP() << "a real-time figure of the optimised build; the sanitizer suite runs the shorter "    \
                      "end-to-end tests";                                                                   \
  } while (0)

}  // namespace softpick::testing
