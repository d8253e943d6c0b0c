// Masked disparity on rendered pairs: inside the fruit's mask it is the true
// disparity to a fraction of a pixel, outside it is +inf; a region of the right
// image pasted over with other texture (its left pixels have no true match) becomes
// holes under the left–right check and the uniqueness test; SGBM is selectable; bad
// options are named.
#include "softpick/monitor/masked_disparity.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>
#include <vector>

#include "monitor/monitor_scenes.hpp"
#include "softpick/core/errors.hpp"

namespace softpick::monitor {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
using softpick::testing::SyntheticStereo;

const SyntheticStereo& pair(int width) {
  if (width == 320) {
    static const SyntheticStereo s320 = softpick::testing::render_stereo(test::rig(320));
    return s320;
  }
  static const SyntheticStereo s640 = softpick::testing::render_stereo(test::rig(640));
  return s640;
}

struct Errors {
  double known_fraction = 0;  ///< of the mask's pixels
  double median_px = 0, p95_px = 0;
  int outside = 0;            ///< finite values outside the mask
};

Errors errors(const cv::Mat& disparity, const SyntheticStereo& s) {
  std::vector<double> e;
  Errors out;
  for (int y = 0; y < disparity.rows; ++y)
    for (int x = 0; x < disparity.cols; ++x) {
      const float d = disparity.at<float>(y, x);
      if (s.fruit_mask.at<uchar>(y, x) == 0) {
        out.outside += std::isfinite(d) ? 1 : 0;
        continue;
      }
      if (std::isfinite(d)) e.push_back(std::abs(d - s.disparity_px.at<float>(y, x)));
    }
  out.known_fraction = static_cast<double>(e.size()) / cv::countNonZero(s.fruit_mask);
  if (!e.empty()) {
    std::sort(e.begin(), e.end());
    out.median_px = e[e.size() / 2];
    out.p95_px = e[e.size() * 95 / 100];
  }
  return out;
}

class MonitorDisparity : public ::testing::TestWithParam<int> {};

TEST_P(MonitorDisparity, IsTheTrueDisparityInsideTheMaskAndUnknownOutside) {
  const SyntheticStereo& s = pair(GetParam());
  const DisparityOptions o = test::disparity_for(test::rectifier_of(s).geometry);
  const cv::Mat d = masked_disparity(s.left, s.right, s.fruit_mask, s.right_fruit_mask, o);
  ASSERT_EQ(d.size(), s.left.size());
  ASSERT_EQ(d.type(), CV_32F);
  const Errors e = errors(d, s);
  RecordProperty("known_fraction", std::to_string(e.known_fraction));
  RecordProperty("median_error_px", std::to_string(e.median_px));
  RecordProperty("p95_error_px", std::to_string(e.p95_px));
  EXPECT_EQ(e.outside, 0);
  EXPECT_GT(e.known_fraction, 0.6);
  EXPECT_LT(e.median_px, 0.2);
  EXPECT_LT(e.p95_px, 0.8);
  // Unknown is +inf (Middlebury's convention), never NaN.
  EXPECT_EQ(cv::countNonZero(d != d), 0);
  EXPECT_TRUE(std::isinf(d.at<float>(0, 0)) && d.at<float>(0, 0) > 0);
}

TEST_P(MonitorDisparity, SemiGlobalMatchingIsSelectable) {
  const SyntheticStereo& s = pair(GetParam());
  DisparityOptions o = test::disparity_for(test::rectifier_of(s).geometry);
  o.matcher = Matcher::semi_global;
  o.block_size_px = 5;
  const Errors e = errors(masked_disparity(s.left, s.right, s.fruit_mask, s.right_fruit_mask, o), s);
  EXPECT_EQ(e.outside, 0);
  EXPECT_GT(e.known_fraction, 0.6);
  EXPECT_LT(e.median_px, 0.3);
}

INSTANTIATE_TEST_SUITE_P(Sizes, MonitorDisparity, ::testing::Values(320, 640),
                         [](const auto& info) { return "w" + std::to_string(info.param); });

TEST(MonitorDisparityChecks, AMismatchedRegionBecomesHoles) {
  const SyntheticStereo& s = pair(320);
  // A 36 × 36 px patch of the fruit in the left image; where it should be in the
  // right image, the right camera sees other peel-coloured texture instead (fresh
  // seeded noise), so nothing in the search range is its match.
  const cv::Rect patch(s.fruit_box.x + 40, s.fruit_box.y + 36, 36, 36);
  const int d = cvRound(s.disparity_px.at<float>(patch.y + 18, patch.x + 18));
  cv::Mat right = s.right.clone();
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0, 25);
  const cv::Rect target(patch.x - d - 8, patch.y - 8, patch.width + 16, patch.height + 16);
  for (int y = target.y; y < target.br().y; ++y)
    for (int x = target.x; x < target.br().x; ++x) {
      const double k = 1 + n(rng) / 100;
      right.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(30 * k), cv::saturate_cast<uchar>(110 * k),
                                            cv::saturate_cast<uchar>(210 * k));
    }
  DisparityOptions o = test::disparity_for(test::rectifier_of(s).geometry);
  const cv::Rect inner(patch.x + 6, patch.y + 6, patch.width - 12, patch.height - 12);
  auto known = [&](const DisparityOptions& opt) {
    const cv::Mat disp = masked_disparity(s.left, right, s.fruit_mask, s.right_fruit_mask, opt);
    return static_cast<double>(cv::countNonZero(disp(inner) < 1e30f)) / inner.area();
  };
  // Without the checks the matcher reports something for most of the patch ...
  DisparityOptions unchecked = o;
  unchecked.lr_tolerance_px = -1;
  unchecked.uniqueness_ratio = 0;
  unchecked.speckle_size_px = 0;
  const double none = known(unchecked);
  RecordProperty("known_unchecked", std::to_string(none));
  EXPECT_GT(none, 0.5);
  // ... each check alone removes much of it (a wrong match is consistent both ways
  // by chance as often as it is unique by chance) ...
  DisparityOptions lr = unchecked;
  lr.lr_tolerance_px = 1.0;
  RecordProperty("known_lr_only", std::to_string(known(lr)));
  EXPECT_LT(known(lr), 0.6 * none);
  DisparityOptions unique = unchecked;
  unique.uniqueness_ratio = o.uniqueness_ratio;
  EXPECT_LT(known(unique), 0.6 * none);
  // ... and together with the speckle filter (the defaults) they leave holes.
  RecordProperty("known_both", std::to_string(known(o)));
  EXPECT_LT(known(o), 0.1);
}

TEST(MonitorDisparityChecks, BadOptionsAreNamed) {
  auto message = [](const DisparityOptions& o) {
    try {
      validate(o);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no InputError");
  };
  DisparityOptions o;
  o.num_disparities_px = 50;
  EXPECT_THAT(message(o), AllOf(HasSubstr("num_disparities_px"), HasSubstr("50")));
  o = {};
  o.block_size_px = 10;
  EXPECT_THAT(message(o), AllOf(HasSubstr("block_size_px"), HasSubstr("10")));
  o = {};
  o.min_disparity_px = -4;
  EXPECT_THAT(message(o), AllOf(HasSubstr("min_disparity_px"), HasSubstr("-4")));
  EXPECT_THROW(MaskedMatcher{o}, InputError);
  const cv::Mat img(240, 320, CV_8UC3, cv::Scalar::all(0)), mask(120, 160, CV_8U, cv::Scalar(0));
  try {
    masked_disparity(img, img, mask, mask);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), AllOf(HasSubstr("left mask"), HasSubstr("160×120")));
  }
}

TEST(MonitorDisparityChecks, AnEmptyMaskGivesAllUnknown) {
  const SyntheticStereo& s = pair(320);
  const cv::Mat none = cv::Mat::zeros(s.left.size(), CV_8U);
  const cv::Mat d = masked_disparity(s.left, s.right, none, s.right_fruit_mask);
  EXPECT_EQ(cv::countNonZero(d < 1e30f), 0);
}

TEST(MonitorDisparityChecks, TheMatcherReusesTheBufferOnlyWhenNobodyElseHoldsIt) {
  const SyntheticStereo& s = pair(320);
  MaskedMatcher m(test::disparity_for(test::rectifier_of(s).geometry));
  cv::Mat d;
  m.compute(s.left, s.right, s.fruit_mask, s.right_fruit_mask, d);
  const uchar* first = d.data;
  m.compute(s.left, s.right, s.fruit_mask, s.right_fruit_mask, d);
  EXPECT_EQ(d.data, first) << "reused";
  const cv::Mat kept = d;
  const float before = kept.at<float>(s.fruit_box.y + 50, s.fruit_box.x + 50);
  const cv::Mat none = cv::Mat::zeros(s.left.size(), CV_8U);
  m.compute(s.left, s.right, none, s.right_fruit_mask, d);
  EXPECT_NE(d.data, kept.data) << "a buffer someone still holds is not overwritten";
  EXPECT_EQ(kept.at<float>(s.fruit_box.y + 50, s.fruit_box.x + 50), before);
}

}  // namespace
}  // namespace softpick::monitor
