// Bad input on the command line that docs/bad_input.md lists and the other CLI
// tests do not show: options softpick does not know or values it cannot take, a
// config or calibration file that is not there, a file that is not an image,
// calibration image folders that do not match their poses, their other camera or
// their intrinsics, and a recording whose frames.csv is malformed. Each exits with
// code 2 (bad input) and names the file or option and what was expected; none
// writes its output.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "support/cell_folder.hpp"
#include "support/run_command.hpp"
#include "support/temp_dir.hpp"

namespace softpick {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::run_command;
using testing::softpick_cli;
using testing::source_dir;
using testing::TempDir;

std::string sample_belt() { return (source_dir() / "tests/data/sample_belt.png").string(); }
std::string sim_config() { return (source_dir() / "config/sim.yaml").string(); }

void write_png(const fs::path& p, int width, int height) {
  fs::create_directories(p.parent_path());
  ASSERT_TRUE(cv::imwrite(p.string(), cv::Mat(height, width, CV_8UC3, cv::Scalar(90, 140, 60))));
}

// ---- options -------------------------------------------------------------------------------

TEST(BadInputCli, UnknownOptionExitsTwoNamingIt) {
  const auto r = run_command({softpick_cli(), "detect", sample_belt(), "--frobnicate"});
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_THAT(r.err, HasSubstr("The following argument was not expected: --frobnicate"));
}

// DEFECT (docs/bad_input.md, "Known defects"): an unknown command exits 2 but the
// message is CLI11's "A subcommand is required", which does not name the word
// given. Enable once main.cpp names it.
TEST(BadInputCli, UnknownCommandIsNamed) {
  const auto r = run_command({softpick_cli(), "frobnicate"});
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_THAT(r.err, HasSubstr("frobnicate"));
}

TEST(BadInputCli, OptionValuesOutOfRangeOrOfTheWrongTypeExitTwo) {
  TempDir dir;
  const auto many = run_command({softpick_cli(), "run", "--picks", "many", "--log-dir", (dir / "logs").string()});
  EXPECT_EQ(many.exit_code, 2) << many.out << many.err;
  EXPECT_THAT(many.err, HasSubstr("--picks: Value many"));
  const auto zero = run_command({softpick_cli(), "run", "--picks", "0", "--log-dir", (dir / "logs").string()});
  EXPECT_EQ(zero.exit_code, 2) << zero.out << zero.err;
  EXPECT_THAT(zero.err, HasSubstr("--picks: Value 0"));
  const auto port = run_command({softpick_cli(), "arm", "status", "--config", sim_config(), "--port", "70000"});
  EXPECT_EQ(port.exit_code, 2) << port.out << port.err;
  EXPECT_THAT(port.err, HasSubstr("--port: Value 70000 not in range 1 to 65535"));
  const auto link = run_command({softpick_cli(), "arm", "status", "--config", sim_config(), "--link", "ethercat"});
  EXPECT_EQ(link.exit_code, 2) << link.out << link.err;
  EXPECT_THAT(link.err, HasSubstr("--link: ethercat not in {rtde,modbus}"));
  EXPECT_FALSE(fs::exists(dir / "logs")) << "a refused command line starts nothing";
}

TEST(BadInputCli, ArmMovePoseOfFiveNumbersIsRefused) {
  const auto r = run_command({softpick_cli(), "arm", "move", "--config", sim_config(), "--pose=0.05,-0.42,0.4,3.14,0"});
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_THAT(r.err, HasSubstr("'0.05,-0.42,0.4,3.14,0'"));
  EXPECT_THAT(r.err, HasSubstr("expected 6 numbers"));
}

// ---- files named on the command line ----------------------------------------------------------

TEST(BadInputCli, MissingConfigFileExitsTwoNamingIt) {
  TempDir dir;
  const auto missing = dir / "no-such-cell.yaml";
  const auto r = run_command({softpick_cli(), "detect", sample_belt(), "--config", missing.string()});
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_THAT(r.err, HasSubstr(missing.string() + ": cannot open file"));
}

TEST(BadInputCli, ATextFileGivenAsAnImageExitsTwo) {
  TempDir dir;
  const auto notes = dir.write("notes.png", "these are not pixels\n");
  const auto r = run_command({softpick_cli(), "detect", notes.string(), "--config", sim_config()});
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_THAT(r.err, HasSubstr(notes.string() + ": cannot read image"));
}

TEST(BadInputCli, CalibrationFileNamedByTheConfigMissingExitsTwo) {
  TempDir dir;
  const auto config = testing::make_cell_folder(dir, [](std::string& yaml) {
    const std::string from = "../calib/sim_intrinsics.yaml";
    yaml.replace(yaml.find(from), from.size(), "../calib/no_such_intrinsics.yaml");
  });
  const auto r = run_command(
      {softpick_cli(), "detect", sample_belt(), "--config", config.string(), "--pose=0.05,-0.42,0.45,3.14159265,0,0"});
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_THAT(r.err, HasSubstr("no_such_intrinsics.yaml: file does not exist"));
}

// ---- calibration image folders --------------------------------------------------------------

TEST(BadInputCli, CalibrationImagesThatCannotBeReadOrDifferInSize) {
  TempDir dir;
  dir.write("broken/view_0.png", "not a PNG");
  const auto broken = run_command({softpick_cli(), "calibrate", "intrinsics", "--images", (dir / "broken").string(),
                                   "--out", (dir / "k.yaml").string()});
  EXPECT_EQ(broken.exit_code, 2) << broken.out << broken.err;
  EXPECT_THAT(broken.err, HasSubstr("view_0.png: cannot read image (missing, truncated or not an image)"));

  write_png(dir / "mixed/view_0.png", 64, 48);
  write_png(dir / "mixed/view_1.png", 32, 24);
  const auto mixed = run_command({softpick_cli(), "calibrate", "intrinsics", "--images", (dir / "mixed").string(),
                                  "--out", (dir / "k.yaml").string()});
  EXPECT_EQ(mixed.exit_code, 2) << mixed.out << mixed.err;
  EXPECT_THAT(mixed.err, HasSubstr("view_1.png: image is 32x24 px but"));
  EXPECT_THAT(mixed.err, HasSubstr("view_0.png is 64x48 px"));

  fs::create_directories(dir / "empty");
  const auto empty = run_command({softpick_cli(), "calibrate", "intrinsics", "--images", (dir / "empty").string(),
                                  "--out", (dir / "k.yaml").string()});
  EXPECT_EQ(empty.exit_code, 2) << empty.out << empty.err;
  EXPECT_THAT(empty.err, HasSubstr("no images (png, jpg, bmp, tif) in the folder"));

  const auto file = dir.write("view.png", "x");
  const auto not_folder = run_command({softpick_cli(), "calibrate", "intrinsics", "--images", file.string(), "--out",
                                       (dir / "k.yaml").string()});
  EXPECT_EQ(not_folder.exit_code, 2) << not_folder.out << not_folder.err;
  EXPECT_THAT(not_folder.err, HasSubstr("--images '" + file.string() + "': not a folder"));
  EXPECT_FALSE(fs::exists(dir / "k.yaml"));
}

TEST(BadInputCli, HandEyeImagesAndPosesThatDoNotMatch) {
  TempDir dir;
  for (int i = 0; i < 3; ++i) write_png(dir / "images" / ("view_" + std::to_string(i) + ".png"), 64, 48);
  dir.write("two.txt", "# units: m\n# rotation: axis-angle\n0.4 -0.1 0.3 3.1 0.1 0\n0.42 -0.12 0.31 2.9 -0.2 0.3\n");
  const std::string intrinsics = (source_dir() / "calib/sim_nominal_intrinsics.yaml").string();
  const auto count = run_command({softpick_cli(), "calibrate", "handeye", "--images", (dir / "images").string(),
                                  "--poses", (dir / "two.txt").string(), "--intrinsics", intrinsics, "--out",
                                  (dir / "he.yaml").string()});
  EXPECT_EQ(count.exit_code, 2) << count.out << count.err;
  EXPECT_THAT(count.err, HasSubstr("holds 3 images but --poses"));
  EXPECT_THAT(count.err, HasSubstr("holds 2 poses: they are matched in order"));

  dir.write("three.txt", "# units: m\n# rotation: axis-angle\n0.4 -0.1 0.3 3.1 0.1 0\n0.42 -0.12 0.31 2.9 -0.2 0.3\n"
                         "0.38 -0.08 0.33 3.0 0.2 -0.1\n");
  const auto size = run_command({softpick_cli(), "calibrate", "handeye", "--images", (dir / "images").string(),
                                 "--poses", (dir / "three.txt").string(), "--intrinsics", intrinsics, "--out",
                                 (dir / "he.yaml").string()});
  EXPECT_EQ(size.exit_code, 2) << size.out << size.err;
  EXPECT_THAT(size.err, HasSubstr("is for 640x480 px images but the images are 64x48 px"));
  EXPECT_FALSE(fs::exists(dir / "he.yaml"));
}

TEST(BadInputCli, StereoFoldersOfDifferentCounts) {
  TempDir dir;
  write_png(dir / "left/a.png", 64, 48);
  write_png(dir / "left/b.png", 64, 48);
  write_png(dir / "right/a.png", 64, 48);
  const auto r = run_command({softpick_cli(), "calibrate", "stereo", "--left", (dir / "left").string(), "--right",
                              (dir / "right").string(), "--out", (dir / "stereo.yaml").string()});
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_THAT(r.err, HasSubstr("holds 2 images but --right"));
  EXPECT_THAT(r.err, HasSubstr("holds 1: they are paired in order"));
  EXPECT_FALSE(fs::exists(dir / "stereo.yaml"));
}

// ---- recordings ---------------------------------------------------------------------------------

TEST(BadInputCli, DryRunOfARecordingWithAMalformedFramesCsvExitsTwoNamingTheLine) {
  TempDir dir;
  write_png(dir / "session/frame_000000.png", 64, 48);
  dir.write("session/frames.csv",
            "index,robot_time_s,x_m,y_m,z_m,rx_rad,ry_rad,rz_rad,encoder_count,camera,image\n"
            "0,soon,0.1,0.2,0.3,0,0,0,,eye,frame_000000.png\n");
  const auto r = run_command({softpick_cli(), "dry-run", (dir / "session").string(), "--out", (dir / "out").string()});
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_THAT(r.err, HasSubstr("frames.csv:2: robot_time_s 'soon'"));
}

}  // namespace
}  // namespace softpick
