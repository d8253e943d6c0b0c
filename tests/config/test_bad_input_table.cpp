// Bad cell configs that docs/bad_input.md lists and tests/config/test_cell_config.cpp
// does not show: a file that is not YAML at all (an image), a YAML syntax error's
// line, a map or a list where a number is expected, a choice of camera or valve kind
// that does not exist, an empty path. Each is refused with a ConfigError naming the
// file, the key and what was expected.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <string>

#include "softpick/config/cell_config.hpp"
#include "softpick/core/errors.hpp"
#include "support/sim_config_text.hpp"
#include "support/temp_dir.hpp"

namespace softpick {
namespace {

using testing::line_containing;
using testing::sim_with;
using testing::sim_yaml;
using ::testing::HasSubstr;
using testing::source_dir;
using testing::TempDir;

/// The ConfigError loading `path` throws (fails the test when it throws none).
ConfigError error_loading(const std::filesystem::path& path) {
  try {
    (void)load_cell_config(path);
  } catch (const ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "no ConfigError loading " << path;
  return ConfigError("", 0, "", "no error");
}

/// Loading `yaml` fails naming the file, `key` at the line of `line_of` and `expected`.
void expect_refused(const std::string& yaml, const std::string& key, const std::string& expected,
                    const std::string& line_of) {
  TempDir dir;
  const auto path = dir.write("cell.yaml", yaml);
  const ConfigError e = error_loading(path);
  EXPECT_EQ(e.file(), path.string()) << e.what();
  EXPECT_EQ(e.key(), key) << e.what();
  EXPECT_THAT(e.what(), HasSubstr("key '" + key + "'"));
  EXPECT_THAT(e.what(), HasSubstr(expected));
  EXPECT_EQ(e.line(), line_containing(yaml, line_of)) << e.what();
  EXPECT_THAT(e.what(), HasSubstr(path.string() + ":" + std::to_string(e.line()) + ":"));
}

TEST(BadInputConfig, AnImageGivenAsTheConfigIsAYamlErrorNamingTheFile) {
  TempDir dir;
  // The start of a real PNG under a config's name.
  std::ifstream in(source_dir() / "tests/data/sample_belt.png", std::ios::binary);
  const std::string png = std::string(std::istreambuf_iterator<char>(in), {}).substr(0, 600);
  ASSERT_EQ(png.substr(1, 3), "PNG");
  const auto path = dir.write("cell.yaml", png);
  const ConfigError e = error_loading(path);
  EXPECT_EQ(e.file(), path.string());
  EXPECT_THAT(e.what(), HasSubstr("YAML syntax error"));
  EXPECT_GT(e.line(), 0) << e.what();
  EXPECT_THAT(e.what(), HasSubstr(path.string() + ":" + std::to_string(e.line()) + ":"));
}

TEST(BadInputConfig, SyntaxErrorNamesItsLine) {
  // An unclosed flow list: the error points at a line of the file.
  const std::string yaml = sim_with("  workspace_max_m: [0.70, 0.10, 0.70]", "  workspace_max_m: [0.70, 0.10, 0.70");
  TempDir dir;
  const auto path = dir.write("cell.yaml", yaml);
  const ConfigError e = error_loading(path);
  EXPECT_THAT(e.what(), HasSubstr("YAML syntax error"));
  EXPECT_GT(e.line(), 0) << e.what();
  EXPECT_THAT(e.what(), HasSubstr(path.string() + ":" + std::to_string(e.line()) + ":"));
}

TEST(BadInputConfig, AMapWhereANumberIsExpected) {
  expect_refused(sim_with("    threshold: 135", "    threshold: {value: 135}"), "vision.threshold.threshold",
                 "expected an integer in [0, 255], got a map", "threshold: {value: 135}");
}

TEST(BadInputConfig, AListWhereANumberIsExpected) {
  expect_refused(sim_with("  max_speed_m_s: 1.0", "  max_speed_m_s: [1.0, 2.0]"), "arm.max_speed_m_s",
                 "expected a number in [0.001, 3], got a list", "max_speed_m_s: [1.0, 2.0]");
}

TEST(BadInputConfig, ARequiredKeyWithoutAValueIsMissing) {
  expect_refused(sim_with("  belt_height_m: 0.0", "  belt_height_m:"), "back_projection.belt_height_m",
                 "missing required key", "belt_height_m:");
}

TEST(BadInputConfig, UnknownCameraOrValveKind) {
  expect_refused(sim_with("  kind: sim                 # sim | v4l2 | folder", "  kind: webcam"), "camera.kind",
                 "expected one of sim, v4l2, gstreamer, url, folder, got 'webcam'", "kind: webcam");
  expect_refused(sim_with("  kind: sim                 # sim | gpiod", "  kind: solenoid"), "valve.kind",
                 "expected one of sim, gpiod, robot_output, got 'solenoid'", "kind: solenoid");
}

TEST(BadInputConfig, EmptyCalibrationPath) {
  expect_refused(sim_with("  intrinsics_file: ../calib/sim_intrinsics.yaml", "  intrinsics_file: \"\""),
                 "camera.intrinsics_file", "expected a path, got an empty string", "intrinsics_file: \"\"");
}

// DEFECT (docs/bad_input.md, "Known defects"): a folder given as the config opens
// as a stream, and reading it throws std::ios_base::failure ("basic_filebuf::underflow
// error reading the file: Is a directory") instead of a ConfigError: the CLI says
// "unexpected error", exits 1 and names no file. Enable once load_cell_config
// checks for a folder.
TEST(BadInputConfig, AFolderGivenAsTheConfigIsAConfigErrorNamingIt) {
  TempDir dir;
  const auto path = dir / "cell.yaml";
  std::filesystem::create_directories(path);
  const ConfigError e = error_loading(path);
  EXPECT_EQ(e.file(), path.string());
  EXPECT_THAT(e.what(), HasSubstr("folder"));
}

// DEFECT (docs/bad_input.md, "Known defects"): a key given twice in one map is
// accepted without a word (one of the two values is used). Enable once the YAML
// reader refuses duplicate keys.
TEST(BadInputConfig, DISABLED_AKeyGivenTwiceIsRefused) {
  expect_refused(sim_with("    threshold: 135", "    threshold: 135\n    threshold: 250"), "vision.threshold.threshold",
                 "twice", "threshold: 250");
}

TEST(BadInputConfig, MissingFileNamesTheFile) {
  TempDir dir;
  const auto path = dir / "no-such-cell.yaml";
  const ConfigError e = error_loading(path);
  EXPECT_EQ(e.file(), path.string());
  EXPECT_THAT(e.what(), HasSubstr(path.string() + ": cannot open file"));
}

}  // namespace
}  // namespace softpick
