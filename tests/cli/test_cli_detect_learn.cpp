// `softpick detect --learn DIR` as a user runs it: a few hard-light frames of the
// simulated cell, labelled from its ground truth, learned into a colour model in
// the config's calibration folder; the config pointed at it, the detector then
// finds every fruit of other seeds within the bar; bad labels are named.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>

#include "softpick/config/cell_config.hpp"
#include "softpick/core/pose.hpp"
#include "softpick/sim/scene.hpp"
#include "softpick/vision/colour_model.hpp"
#include "softpick/vision/detector.hpp"
#include "support/cell_folder.hpp"
#include "support/run_command.hpp"
#include "support/sim_ground_truth.hpp"
#include "support/temp_dir.hpp"

using ::testing::HasSubstr;
using namespace softpick::testing;

namespace {

softpick::sim::Scene scene(const std::string& name) {
  return softpick::sim::load_scene(source_dir() / "config/scenes" / (name + ".yaml"));
}

Eigen::Isometry3d look_pose() {
  return softpick::isometry_from_ur_pose(softpick::load_cell_config(source_dir() / "config/sim.yaml").look_pose);
}

/// Renders the hard-light table for each seed into `dir` (frame_<seed>.png) and
/// writes DIR/labels.yaml from the truth: each fruit's silhouette as a circle of
/// its centroid and equivalent radius.
void write_labelled_frames(const std::filesystem::path& dir, const std::vector<std::uint32_t>& seeds) {
  const auto s = scene("hard_light");
  std::string labels = "images:\n";
  for (const std::uint32_t seed : seeds) {
    const SimFrame frame = render_sim_frame(s, seed, look_pose(), 0.0);
    const std::string name = fmt::format("frame_{}.png", seed);
    ASSERT_TRUE(cv::imwrite((dir / name).string(), frame.bgr));
    std::map<std::string, std::vector<std::string>> rows;
    for (const auto& t : frame.fruit)
      rows[t.type].push_back(
          fmt::format("[{:.2f}, {:.2f}, {:.2f}]", t.centroid_px.x, t.centroid_px.y, 0.5 * t.diameter_px));
    labels += "  " + name + ":\n";
    for (const auto& [type, r] : rows) labels += fmt::format("    {}: [{}]\n", type, fmt::join(r, ", "));
  }
  std::ofstream(dir / "labels.yaml") << labels;
}

/// A cell folder (tmp/config/sim.yaml, its own tmp/calib) and tmp/frames with
/// the labelled frames of `seeds`.
class CliDetectLearn : public ::testing::Test {
 protected:
  void make(const std::vector<std::uint32_t>& seeds, bool config_names_model) {
    config = make_cell_folder(tmp, [&](std::string& yaml) {
      if (config_names_model)
        yaml.replace(yaml.find("vision:\n"), 8, "vision:\n  colour_model_file: ../calib/colour_model.yaml\n");
    });
    std::filesystem::create_directories(frames);
    write_labelled_frames(frames, seeds);
  }
  CommandResult learn(const std::vector<std::string>& extra = {}) const {
    std::vector<std::string> argv{softpick_cli(), "detect", "--learn", frames.string(), "--config", config.string()};
    argv.insert(argv.end(), extra.begin(), extra.end());
    return run_command(argv, 120);
  }
  TempDir tmp;
  std::filesystem::path config, frames = tmp / "frames";
};

TEST_F(CliDetectLearn, LearnsAColourModelThatFindsEveryFruitOfOtherSeeds) {
  make({11, 12, 13}, true);
  // The config names a model that does not exist yet: --learn writes it there.
  const auto r = learn();
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  const auto model_file = tmp / "calib" / "colour_model.yaml";
  EXPECT_THAT(r.out, HasSubstr("saved " + model_file.string()));
  EXPECT_THAT(r.out, HasSubstr("from 24 labelled fruit in 3 images"));
  ASSERT_TRUE(std::filesystem::exists(model_file));

  // Reloaded through the config, it is the detector's.
  const softpick::CellConfig cell = softpick::load_cell_config(config);
  ASSERT_NE(cell.vision.chroma.colour_model, nullptr);
  EXPECT_EQ(cell.vision.chroma.colour_model->classes().size(), 5u) << "apple, lemon, lime, orange, peach";
  // Other seeds, and the other scene: every fruit, centroid within 3 % of its
  // diameter. Measured when written: worst 1.9 % (hard light, seeds 1–3), 1.7 %
  // (changing light at its dimmest, 5.25 s).
  const std::vector<std::pair<std::string, double>> scenes_at{{"hard_light", 0.0}, {"changing_light", 5.25}};
  for (const auto& [name, t_s] : scenes_at) {
    const auto s = scene(name);
    for (std::uint32_t seed = 1; seed <= 3; ++seed) {
      const SimFrame frame = render_sim_frame(s, seed, look_pose(), t_s);
      const DetectionScore score = score_detections(frame, softpick::detect_fruit(frame.bgr, cell.vision));
      const std::string what = fmt::format("{} seed {}", name, seed);
      EXPECT_EQ(score.missed, 0) << what << "\n" << score.report;
      EXPECT_EQ(score.spurious, 0) << what << "\n" << score.report;
      EXPECT_LE(score.worst_error_pct, 3.0) << what << "\n" << score.report;
    }
  }
  // And `softpick detect` with that config uses it.
  const SimFrame other = render_sim_frame(scene("hard_light"), 4, look_pose(), 0.0);
  const auto image = (tmp / "other.png").string();
  ASSERT_TRUE(cv::imwrite(image, other.bgr));
  const auto d = run_command({softpick_cli(), "detect", image, "--config", config.string()}, 60);
  ASSERT_EQ(d.exit_code, 0) << d.err;
  EXPECT_THAT(d.out, HasSubstr(fmt::format("{} fruit (chroma,", other.fruit.size())));
}

TEST_F(CliDetectLearn, WithoutAModelFileInTheConfigItGoesToTheCalibrationFolder) {
  make({11}, false);
  const auto r = learn();
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_TRUE(std::filesystem::exists(tmp / "calib" / "colour_model.yaml")) << r.out;
  EXPECT_THAT(r.out, HasSubstr("to use it, set vision.colour_model_file:"));
  // --out chooses the file.
  const auto out = tmp / "elsewhere" / "model.yaml";
  const auto o = learn({"--out", out.string()});
  ASSERT_EQ(o.exit_code, 0) << o.out << o.err;
  EXPECT_TRUE(std::filesystem::exists(out));
}

TEST_F(CliDetectLearn, BadLabelsExitTwoNamingFileKeyAndExpectation) {
  make({11}, false);
  const auto labels = frames / "labels.yaml";
  {
    std::ofstream(labels) << "images:\n  frame_11.png:\n    orange: [[312.5, 240.0]]\n";
    const auto r = learn();
    EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
    EXPECT_THAT(r.err, HasSubstr(labels.string() + ":3: key 'images.frame_11.png.orange'"));
    EXPECT_THAT(r.err, HasSubstr("expected a list of 3 numbers"));
  }
  {
    std::ofstream(labels) << "images:\n  frame_99.png:\n    orange: [[312.5, 240.0, 30]]\n";
    const auto r = learn();
    EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
    EXPECT_THAT(r.err, HasSubstr("frame_99.png"));
    EXPECT_THAT(r.err, HasSubstr("cannot read image"));
  }
  {
    std::filesystem::remove(labels);
    const auto r = learn();
    EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
    EXPECT_THAT(r.err, HasSubstr(labels.string()));
    EXPECT_THAT(r.err, HasSubstr("cannot open file"));
  }
  EXPECT_FALSE(std::filesystem::exists(tmp / "calib" / "colour_model.yaml")) << "nothing saved";
}

TEST(CliDetectLearnHelp, ShowsTheLabelFormat) {
  const auto r = run_command({softpick_cli(), "detect", "--help"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_THAT(r.out, HasSubstr("--learn"));
  EXPECT_THAT(r.out, HasSubstr("labels.yaml"));
  EXPECT_THAT(r.out, HasSubstr("[u_px, v_px, radius_px]"));
  // Images or --learn, not both, and not neither.
  EXPECT_EQ(run_command({softpick_cli(), "detect", "a.png", "--learn", "dir"}).exit_code, 2);
  const auto none = run_command({softpick_cli(), "detect"});
  EXPECT_EQ(none.exit_code, 2);
  EXPECT_THAT(none.err, HasSubstr("--learn DIR"));
}

}  // namespace
