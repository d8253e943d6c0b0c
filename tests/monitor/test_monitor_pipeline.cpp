// The whole monitor on rendered grasps (tests/support/synthetic_stereo): a
// textured fruit 0.25 m from a 60 mm stereo pair, squeezed along x between two
// fingers in 1 mm steps. Against the renderer's truth: the mesh's vertices lie
// within a millimetre (RMS) of the true surface at both working sizes, the
// indentation follows the squeeze within a millimetre, the fingers leave holes
// (never vertices), and a grasp's frames and files hold together.
#include "softpick/monitor/deformation_monitor.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <map>
#include <memory>

#include "monitor/monitor_scenes.hpp"
#include "softpick/monitor/mesh_io.hpp"
#include "support/temp_dir.hpp"
#include "support/text_files.hpp"

namespace softpick::monitor {
namespace {

using softpick::testing::SyntheticStereo;

/// Rendered once per (size, fingers, squeeze): the renderer takes a while at 640.
const SyntheticStereo& grasp(int width, bool fingers, double squeeze_mm) {
  static std::map<std::tuple<int, bool, double>, std::unique_ptr<SyntheticStereo>> cache;
  auto& slot = cache[{width, fingers, squeeze_mm}];
  if (!slot) {
    auto p = test::rig(width);
    p.fingers = fingers;
    p.squeeze_mm = squeeze_mm;
    slot = std::make_unique<SyntheticStereo>(softpick::testing::render_stereo(p));
  }
  return *slot;
}

DeformationMonitor monitor_for(const SyntheticStereo& s) {
  return DeformationMonitor(test::rectifier_of(s), test::learning_region(s), test::options_for(s));
}

cv::Point sample_pixel(const SurfaceMesh& m, int k) {
  return {m.origin_px.x + m.step_px * (k % m.grid_cols), m.origin_px.y + m.step_px * (k / m.grid_cols)};
}

/// RMS distance [mm] of the vertices to the true surface point at their pixel.
double vertex_rms_mm(const SurfaceMesh& m, const SyntheticStereo& s) {
  double sum = 0;
  int n = 0;
  for (std::size_t i = 0; i < m.vertices_m.size(); ++i) {
    const cv::Point px(m.vertex_pixels[i]);
    const cv::Vec3d t = s.point_m.at<cv::Vec3d>(px);
    if (std::isnan(t[0])) continue;  // counted by the caller
    sum += (m.vertices_m[i] - Eigen::Vector3d(t[0], t[1], t[2])).squaredNorm();
    ++n;
  }
  return n == 0 ? 1e9 : 1e3 * std::sqrt(sum / n);
}

class MonitorPipeline : public ::testing::TestWithParam<int> {};

TEST_P(MonitorPipeline, VerticesLieWithinAMillimetreOfTheSurface) {
  const SyntheticStereo& s = grasp(GetParam(), true, 0);
  DeformationMonitor mon = monitor_for(s);
  const MonitorFrame f = mon.process(s.left, s.right);
  ASSERT_GT(f.mesh.vertices_m.size(), 150u);
  ASSERT_GT(f.mesh.faces.size(), 200u);
  int off_fruit = 0;
  for (const cv::Point2f& px : f.mesh.vertex_pixels) off_fruit += s.fruit_mask.at<uchar>(cv::Point(px)) ? 0 : 1;
  EXPECT_EQ(off_fruit, 0) << "every vertex on the fruit";
  const double rms = vertex_rms_mm(f.mesh, s);
  RecordProperty("vertex_rms_mm", std::to_string(rms));
  EXPECT_LT(rms, 1.0);
  // The segmentation followed the fruit in both images.
  EXPECT_GT(cv::countNonZero(f.left_mask & s.fruit_mask), 0.97 * cv::countNonZero(s.fruit_mask));
  EXPECT_GT(cv::countNonZero(f.right_mask & s.right_fruit_mask), 0.97 * cv::countNonZero(s.right_fruit_mask));
}

TEST_P(MonitorPipeline, IndentationFollowsTheSqueeze) {
  DeformationMonitor mon = monitor_for(grasp(GetParam(), false, 0));
  double last_volume = 1;
  for (double squeeze : {0.0, 1.0, 2.0, 3.0, 4.0, 5.0}) {
    const SyntheticStereo& s = grasp(GetParam(), false, squeeze);
    const MonitorFrame f = mon.process(s.left, s.right);
    ASSERT_TRUE(f.measures.has_value());
    const DeformationMeasures& m = *f.measures;
    RecordProperty("indentation_mm_at_" + std::to_string(static_cast<int>(squeeze)), std::to_string(m.max_indentation_mm));
    RecordProperty("vertex_rms_mm_at_" + std::to_string(static_cast<int>(squeeze)),
                   std::to_string(vertex_rms_mm(f.mesh, s)));
    EXPECT_NEAR(m.max_indentation_mm, squeeze, 1.0) << "squeeze " << squeeze << " mm";
    EXPECT_NEAR(s.max_visible_indentation_mm, squeeze, 0.05) << "the dent's deepest point is in view";
    EXPECT_LT(vertex_rms_mm(f.mesh, s), 1.0) << "squeeze " << squeeze << " mm";
    if (squeeze > 0) {
      EXPECT_LT(m.volume_change, last_volume) << "squeeze " << squeeze << " mm";
      EXPECT_GT(m.compared_vertices, 0.8 * m.vertices);
    }
    last_volume = m.volume_change;
  }
}

TEST(MonitorPipelineSeeds, AccuracyHoldsForOtherPeels) {
  // Other seeds: other texture and noise, so the numbers above are no lucky draw.
  for (std::uint32_t seed : {2u, 3u, 4u}) {
    auto p = test::rig(320);
    p.seed = seed;
    const SyntheticStereo contact = softpick::testing::render_stereo(p);
    p.squeeze_mm = 4;
    const SyntheticStereo pressed = softpick::testing::render_stereo(p);
    DeformationMonitor mon = monitor_for(contact);
    const MonitorFrame first = mon.process(contact.left, contact.right);
    const MonitorFrame f = mon.process(pressed.left, pressed.right);
    EXPECT_LT(vertex_rms_mm(first.mesh, contact), 1.0) << "seed " << seed;
    EXPECT_LT(vertex_rms_mm(f.mesh, pressed), 1.0) << "seed " << seed;
    EXPECT_NEAR(f.measures->max_indentation_mm, 4.0, 1.0) << "seed " << seed;
  }
}

INSTANTIATE_TEST_SUITE_P(Sizes, MonitorPipeline, ::testing::Values(320, 640),
                         [](const auto& info) { return "w" + std::to_string(info.param); });

TEST(MonitorPipelineFingers, FingersLeaveHolesAndTheVisibleDentIsMeasured) {
  DeformationMonitor mon = monitor_for(grasp(320, true, 0));
  for (double squeeze : {0.0, 1.0, 2.0, 3.0, 4.0, 5.0}) {
    const SyntheticStereo& s = grasp(320, true, squeeze);
    const MonitorFrame f = mon.process(s.left, s.right);
    ASSERT_TRUE(f.measures.has_value());
    int holes_on_fingers = 0, vertices_on_fingers = 0;
    for (int k = 0; k < f.mesh.grid_cols * f.mesh.grid_rows; ++k) {
      const bool finger = s.finger_mask.at<uchar>(sample_pixel(f.mesh, k)) != 0;
      const int v = f.mesh.vertex_of_sample[static_cast<std::size_t>(k)];
      holes_on_fingers += finger && v == -2 ? 1 : 0;
      vertices_on_fingers += finger && v >= 0 ? 1 : 0;
    }
    EXPECT_EQ(vertices_on_fingers, 0) << "squeeze " << squeeze;
    EXPECT_GE(holes_on_fingers, 10) << "the near finger covers part of the fruit: holes, reported";
    EXPECT_GE(f.mesh.hole_samples, holes_on_fingers);
    // The truth where the monitor could see: the finger covers the contact itself,
    // so the deepest point measurable is beside it.
    double truth = 0;
    for (int k : f.measures->compared_samples) {
      const double t = s.indentation_mm.at<double>(sample_pixel(f.mesh, k));
      if (!std::isnan(t)) truth = std::max(truth, t);
    }
    RecordProperty("indentation_mm_at_" + std::to_string(static_cast<int>(squeeze)),
                   std::to_string(f.measures->max_indentation_mm) + " truth " + std::to_string(truth));
    EXPECT_NEAR(f.measures->max_indentation_mm, truth, 1.0) << "squeeze " << squeeze << " mm";
    EXPECT_LT(truth, s.max_visible_indentation_mm + 1e-9);
    EXPECT_LT(vertex_rms_mm(f.mesh, s), 1.0) << "squeeze " << squeeze << " mm";
  }
}

TEST(MonitorPipelineFrames, TheFirstFrameIsTheReferenceUntilReset) {
  const SyntheticStereo& contact = grasp(320, true, 0);
  const SyntheticStereo& pressed = grasp(320, true, 3);
  DeformationMonitor mon = monitor_for(contact);
  EXPECT_FALSE(mon.has_reference());
  const MonitorFrame first = mon.process(contact.left, contact.right, 10.0);
  ASSERT_TRUE(mon.has_reference());
  ASSERT_TRUE(first.measures.has_value());
  EXPECT_EQ(first.measures->frame, 0);
  EXPECT_DOUBLE_EQ(first.measures->time_s, 10.0);
  EXPECT_DOUBLE_EQ(first.measures->max_indentation_mm, 0);
  EXPECT_GT(first.measures->compared_vertices, 0.8 * first.measures->vertices);

  const cv::Mat kept = first.disparity;
  const cv::Mat kept_copy = kept.clone();
  const MonitorFrame second = mon.process(pressed.left, pressed.right, 10.1);
  EXPECT_EQ(second.measures->frame, 1);
  EXPECT_GT(second.measures->max_indentation_mm, 1.0);
  EXPECT_EQ(cv::norm(kept != kept_copy, cv::NORM_L1), 0) << "a frame the caller keeps is not overwritten";

  mon.reset_reference();
  EXPECT_FALSE(mon.has_reference());
  const MonitorFrame third = mon.process(pressed.left, pressed.right, 10.2);
  EXPECT_TRUE(mon.has_reference());
  EXPECT_EQ(third.measures->frame, 2);
  EXPECT_NEAR(third.measures->max_indentation_mm, 0, 1e-12) << "the pressed frame is the new reference";
}

TEST(MonitorPipelineFrames, AFrameWritesEveryFile) {
  const SyntheticStereo& contact = grasp(320, true, 0);
  const SyntheticStereo& pressed = grasp(320, true, 3);
  DeformationMonitor mon = monitor_for(contact);
  mon.process(contact.left, contact.right, 0.0);
  const MonitorFrame f = mon.process(pressed.left, pressed.right, 0.1);
  const softpick::testing::TempDir dir;
  const auto disp = displacement_per_vertex(f.mesh, *f.measures);
  write_ply(dir / "mesh.ply", f.mesh, PlyEncoding::binary_little_endian, &disp);
  write_ply(dir / "mesh_ascii.ply", f.mesh, PlyEncoding::ascii, &disp);
  write_obj(dir / "mesh.obj", f.mesh);
  write_pfm(dir / "disparity.pfm", f.disparity);
  write_disparity_png(dir / "disparity.png", f.disparity);
  write_mesh_png(dir / "mesh.png", f.mesh, f.left_rect.size(), &disp);
  const cv::Mat back = read_pfm(dir / "disparity.pfm");
  ASSERT_EQ(back.size(), contact.left.size()) << "the left image's full size";
  EXPECT_EQ(std::memcmp(back.data, f.disparity.data, back.total() * 4), 0);
  const auto ascii = softpick::testing::read_lines(dir / "mesh_ascii.ply");
  EXPECT_THAT(ascii, ::testing::Contains("element vertex " + std::to_string(f.mesh.vertices_m.size())));
  EXPECT_THAT(ascii, ::testing::Contains("element face " + std::to_string(f.mesh.faces.size())));
  EXPECT_EQ(ascii.size(), 11 + f.mesh.vertices_m.size() + f.mesh.faces.size());
  EXPECT_THAT(measures_json(*f.measures), ::testing::HasSubstr("\"frame\":1,\"time_s\":0.1,"));
  for (const char* name : {"mesh.ply", "mesh.obj", "disparity.png", "mesh.png"})
    EXPECT_GT(std::filesystem::file_size(dir / name), 100u) << name;
}

}  // namespace
}  // namespace softpick::monitor
