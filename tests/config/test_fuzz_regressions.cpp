// Inputs found by fuzzing the cell config loader (tests/fuzz/targets/fuzz_cell_config.cpp):
// each must be rejected with a ConfigError naming the file and key, never reach
// undefined behaviour or crash. The bytes are embedded as the fuzzer produced them.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
#include <string>

#include "softpick/config/cell_config.hpp"
#include "softpick/core/errors.hpp"
#include "support/temp_dir.hpp"

using ::testing::HasSubstr;

namespace {

// monitor.roi_px went through static_cast<int> unchecked: 1e10 is undefined
// behaviour (UBSan: "outside the range of representable values of type 'int'"),
// and a fraction was silently truncated.
constexpr const char* kRoiOverflow =
    "arm: {link: sim}\n"
    "valve: {kind: sim}\n"
    "camera: {kind: sim, intrinsics_file: i.yaml, hand_eye_file: h.yaml}\n"
    "back_projection: {belt_height_m: 0.0}\n"
    "look_pose: [0, -0.3, 0.5, 3.14, 0, 0]\n"
    "monitor: {roi_px: [1e10, 0, 10, 10]}\n";

void expect_config_error(const std::string& yaml, const std::string& key) {
  softpick::testing::TempDir dir;
  const auto path = dir.write("cell.yaml", yaml);
  try {
    (void)softpick::load_cell_config(path);
    FAIL() << "expected a ConfigError for " << key;
  } catch (const softpick::ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("cell.yaml"));
    EXPECT_THAT(e.what(), HasSubstr(key));
  }
}

TEST(FuzzRegressionConfig, MonitorRoiBeyondIntIsAConfigError) {
  expect_config_error(kRoiOverflow, "monitor.roi_px");
}

TEST(FuzzRegressionConfig, MonitorRoiFractionIsAConfigError) {
  std::string yaml = kRoiOverflow;
  yaml.replace(yaml.find("1e10"), 4, "0.5");
  expect_config_error(yaml, "monitor.roi_px");
}

TEST(FuzzRegressionConfig, MonitorRoiWholePixelsStillLoad) {
  std::string yaml = kRoiOverflow;
  yaml.replace(yaml.find("1e10"), 4, "8");
  softpick::testing::TempDir dir;
  const auto config = softpick::load_cell_config(dir.write("cell.yaml", yaml));
  EXPECT_EQ(config.monitor.roi_px, (std::array<int, 4>{8, 0, 10, 10}));
}

}  // namespace
