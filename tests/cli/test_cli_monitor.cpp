// `softpick monitor` as a user runs it: on the simulated rig, on a pair of images
// written from it (already rectified: --rectified with the rig's focal length and
// baseline), and with bad input (exit code 2, the message names what is wrong).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "softpick/monitor/mesh_io.hpp"
#include "softpick/sim/stereo_rig.hpp"
#include "support/run_command.hpp"
#include "support/temp_dir.hpp"

using ::testing::HasSubstr;
using namespace softpick::testing;
namespace fs = std::filesystem;

namespace {

std::vector<std::string> lines_of(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> out;
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

TEST(CliMonitor, SimulatedRigWritesEveryOutputAndOneMeasureLinePerSqueezedFrame) {
  TempDir dir;
  const auto r = run_command({softpick_cli(), "monitor", "--left", "sim", "--right", "sim", "--sim-squeeze-mm",
                              "0,1,2", "--out", (dir / "out").string()},
                             120);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  for (const char* f : {"disparity.pfm", "disparity.png", "mesh.ply", "mesh_ascii.ply", "mesh.obj", "mesh.png",
                        "measures.jsonl"})
    EXPECT_TRUE(fs::exists(dir / "out" / f)) << f;
  // One line per frame; the first frame is the reference (indentation 0).
  const auto measures = lines_of(dir / "out" / "measures.jsonl");
  ASSERT_EQ(measures.size(), 3u);
  EXPECT_THAT(measures[0], HasSubstr("\"max_indentation_mm\":0"));
  for (const auto& line : measures) EXPECT_THAT(line, HasSubstr("max_indentation_mm"));
  const cv::Mat d = softpick::monitor::read_pfm(dir / "out" / "disparity.pfm");
  EXPECT_EQ(d.cols, 640);
  EXPECT_EQ(d.rows, 480);
  const auto ply = lines_of(dir / "out" / "mesh_ascii.ply");
  ASSERT_FALSE(ply.empty());
  EXPECT_EQ(ply[0], "ply");
}

TEST(CliMonitor, APairOfImagesWithItsGeometryGiven) {
  TempDir dir;
  softpick::sim::StereoRigRenderer rig;
  softpick::sim::HeldFruitState fruit;
  fruit.colour_bgr = {20, 125, 240};
  cv::Mat left, right;
  rig.render(fruit, left, right);
  ASSERT_TRUE(cv::imwrite((dir / "left.png").string(), left));
  ASSERT_TRUE(cv::imwrite((dir / "right.png").string(), right));
  const auto r = run_command({softpick_cli(), "monitor", "--left", (dir / "left.png").string(), "--right",
                              (dir / "right.png").string(), "--rectified", "--focal-px",
                              std::to_string(rig.spec().focal_px), "--baseline-m",
                              std::to_string(rig.spec().baseline_m), "--min-disparity", "112", "--num-disparities",
                              "96", "--out", (dir / "out").string()},
                             120);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_THAT(r.out, HasSubstr("object region from the fruit detector"));
  EXPECT_THAT(r.out, HasSubstr("(reference)"));
  EXPECT_TRUE(fs::exists(dir / "out" / "mesh.obj"));
}

TEST(CliMonitor, BadInputIsExitCodeTwoNamingTheProblem) {
  TempDir dir;
  auto r = run_command({softpick_cli(), "monitor", "--left", (dir / "none.png").string(), "--right",
                        (dir / "none.png").string(), "--out", (dir / "out").string()});
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_THAT(r.err, HasSubstr("none.png"));
  r = run_command({softpick_cli(), "monitor", "--left", "sim", "--right", "sim", "--roi", "10,20,abc,5", "--out",
                   (dir / "out").string()});
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_THAT(r.err, HasSubstr("--roi '10,20,abc,5'"));
  r = run_command({softpick_cli(), "monitor", "--left", "sim", "--right", "sim", "--roi", "600,400,200,200", "--out",
                   (dir / "out").string()});
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_THAT(r.err, HasSubstr("outside the 640x480 px image"));
}

}  // namespace
