// Segmentation by a normalized-RGB histogram learned from a region, back-projected
// in both cameras' frames, then blob analysis: on a rendered pair, the fruit is
// kept in both images, a small blob of the same colour next to it and a large one
// far from it are dropped, a darker frame still segments (the chromaticity does not
// change with brightness), and a region with nothing to learn is refused.
#include "softpick/monitor/object_segmenter.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "monitor/monitor_scenes.hpp"
#include "softpick/core/errors.hpp"

namespace softpick::monitor {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
using softpick::testing::SyntheticStereo;

double iou(const cv::Mat& a, const cv::Mat& b) {
  const int inter = cv::countNonZero(a & b), uni = cv::countNonZero(a | b);
  return uni == 0 ? 1.0 : static_cast<double>(inter) / uni;
}

/// The fruit with fingers, a 4 mm same-coloured bead beside it and a 12 mm ball of
/// the same peel far off in the image's lower left.
const SyntheticStereo& scene() {
  static const SyntheticStereo s = [] {
    auto p = test::rig(320);
    p.fingers = true;
    const Eigen::Isometry3d T = softpick::testing::render_stereo(p).T_object_camera;
    p.distractors.push_back({T * Eigen::Vector3d(-0.028, -0.05, 0.23), 0.004});
    p.distractors.push_back({T * Eigen::Vector3d(-0.085, 0.065, 0.26), 0.012});
    return softpick::testing::render_stereo(p);
  }();
  return s;
}

TEST(MonitorSegmenter, KeepsTheFruitAndDropsSmallAndDistantBlobs) {
  const SyntheticStereo& s = scene();
  // Both distractors are in view, each a blob of its own.
  cv::Mat labels;
  ASSERT_EQ(cv::connectedComponents(s.distractor_mask, labels), 3);
  const ObjectSegmenter seg(s.left, test::learning_region(s));
  EXPECT_EQ(seg.histogram().size(), cv::Size(32, 32));
  double peak = 0;
  cv::minMaxLoc(seg.histogram(), nullptr, &peak);
  EXPECT_FLOAT_EQ(peak, 1.0f);

  cv::Rect hint = s.fruit_box;
  const cv::Mat mask = seg.segment(s.left, hint);
  EXPECT_GT(iou(mask, s.fruit_mask), 0.97);
  EXPECT_EQ(cv::countNonZero(mask & s.distractor_mask), 0);
  EXPECT_EQ(cv::countNonZero(mask & s.finger_mask), 0) << "grey fingers are not orange";
  EXPECT_NEAR(hint.x, s.fruit_box.x, 2);
  EXPECT_NEAR(hint.width, s.fruit_box.width, 3);

  // The right camera sees the fruit about 96 px further left; the hint from the
  // expected disparity finds it there.
  cv::Rect right_hint = s.fruit_box - cv::Point(96, 0);
  const cv::Mat right = seg.segment(s.right, right_hint);
  EXPECT_GT(iou(right, s.right_fruit_mask), 0.97);
}

TEST(MonitorSegmenter, ADistantBlobIsDroppedEvenWhenItIsSearched) {
  const SyntheticStereo& s = scene();
  SegmenterOptions o;
  o.search_margin = 3;  // the whole frame: the far ball is seen, and dropped for its distance
  const ObjectSegmenter seg(s.left, test::learning_region(s), o);
  cv::Rect hint = s.fruit_box;
  const cv::Mat mask = seg.segment(s.left, hint);
  EXPECT_GT(iou(mask, s.fruit_mask), 0.97);
  EXPECT_EQ(cv::countNonZero(mask & s.distractor_mask), 0);
}

TEST(MonitorSegmenter, ADarkerFrameStillSegments) {
  const SyntheticStereo& s = scene();
  const ObjectSegmenter seg(s.left, test::learning_region(s));
  cv::Mat dark;
  s.left.convertTo(dark, -1, 0.6);
  cv::Rect hint = s.fruit_box;
  EXPECT_GT(iou(seg.segment(dark, hint), s.fruit_mask), 0.95);
}

TEST(MonitorSegmenter, NothingThereGivesAnEmptyMaskAndKeepsTheHint) {
  const SyntheticStereo& s = scene();
  const ObjectSegmenter seg(s.left, test::learning_region(s));
  cv::Rect hint(290, 5, 20, 20);
  cv::Mat mask;
  seg.segment(s.left, hint, mask);
  EXPECT_EQ(cv::countNonZero(mask), 0);
  EXPECT_EQ(mask.size(), s.left.size());
  EXPECT_EQ(hint, cv::Rect(290, 5, 20, 20));
}

TEST(MonitorSegmenter, RefusesARegionWithNothingToLearn) {
  const SyntheticStereo& s = scene();
  auto message = [&](const cv::Rect& roi, const SegmenterOptions& o = {}) {
    try {
      ObjectSegmenter seg(s.left, roi, o);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no InputError");
  };
  EXPECT_THAT(message({300, 200, 40, 40}), AllOf(HasSubstr("(300, 200) 40×40"), HasSubstr("not inside")));
  EXPECT_THAT(message({0, 0, 0, 10}), HasSubstr("empty"));
  SegmenterOptions dim;
  dim.min_brightness = 30;  // the background is about 20
  EXPECT_THAT(message({2, 2, 20, 20}, dim), HasSubstr("no pixel brighter than 30"));
  SegmenterOptions bad;
  bad.back_projection_threshold = 1.5;
  EXPECT_THAT(message(test::learning_region(s), bad), AllOf(HasSubstr("back_projection_threshold"), HasSubstr("1.5")));
}

}  // namespace
}  // namespace softpick::monitor
