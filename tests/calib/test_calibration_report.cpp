// The calibration report PNG: its layout size, that it is written and reads back,
// that it shows the data (kept and dropped views differ in colour), and its errors.
#include "softpick/calib/calibration_report.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "softpick/core/errors.hpp"
#include "support/temp_dir.hpp"

namespace softpick {
namespace {

CalibrationReportData sample(int views) {
  CalibrationReportData d;
  d.image_size = {640, 480};
  d.overall_rms_px = 0.2;
  for (int i = 0; i < views; ++i) {
    ReportView v;
    v.name = "v" + std::to_string(i);
    for (int k = 0; k < 20; ++k) {
      v.detected_px.emplace_back(100.0f + 20 * k, 100.0f + 10 * i);
      v.reprojected_px.emplace_back(100.2f + 20 * k, 100.1f + 10 * i);
    }
    v.rms_px = 0.1 + 0.05 * i;
    d.views.push_back(v);
  }
  return d;
}

TEST(CalibrationReport, HasTheDocumentedSize) {
  const cv::Mat img = render_calibration_report(sample(5));
  EXPECT_EQ(img.cols, 2 * 640);
  EXPECT_EQ(img.rows, 480 + kReportBarsHeightPx);
  EXPECT_EQ(img.type(), CV_8UC3);
}

TEST(CalibrationReport, IsWrittenAsPngAndReadsBack) {
  softpick::testing::TempDir dir;
  const auto path = dir / "sub" / "report.png";
  save_calibration_report(path, sample(4));
  const cv::Mat back = cv::imread(path.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(back.empty());
  EXPECT_EQ(back.cols, 1280);
  EXPECT_EQ(back.rows, 480 + kReportBarsHeightPx);
  EXPECT_TRUE(cv::norm(back, render_calibration_report(sample(4)), cv::NORM_INF) == 0);  // PNG is lossless
}

TEST(CalibrationReport, DroppedViewsAreDrawnRedAndKeptOnesGreen) {
  CalibrationReportData d = sample(2);
  d.views[1].dropped = true;
  d.views[1].reprojected_px.clear();
  const cv::Mat img = render_calibration_report(d);
  const cv::Mat bars = img(cv::Rect(0, 0, img.cols, kReportBarsHeightPx));
  auto count = [&](cv::Scalar bgr) {
    cv::Mat mask;
    cv::inRange(bars, bgr - cv::Scalar(2, 2, 2), bgr + cv::Scalar(2, 2, 2), mask);
    return cv::countNonZero(mask);
  };
  EXPECT_GT(count({60, 180, 60}), 1000);  // the kept view's bar
  EXPECT_GT(count({40, 40, 220}), 1000);  // the dropped view's bar
}

TEST(CalibrationReport, HeatMapIsBrightWhereTheCornersAre) {
  const cv::Mat img = render_calibration_report(sample(5));
  const cv::Mat heat = img(cv::Rect(0, kReportBarsHeightPx, 640, 480));
  // JET: no corners → dark blue (128,0,0)-ish; dense → not blue.
  const cv::Vec3b empty = heat.at<cv::Vec3b>(450, 600);
  const cv::Vec3b dense = heat.at<cv::Vec3b>(120, 200);
  EXPECT_GT(empty[0], 100);
  EXPECT_LT(empty[2], 50);
  EXPECT_GT(static_cast<int>(dense[2]) + dense[1], 150);
}

TEST(CalibrationReport, BadDataIsAnInputError) {
  CalibrationReportData d = sample(2);
  d.views[0].reprojected_px.pop_back();
  EXPECT_THROW(render_calibration_report(d), InputError);
  d = sample(1);
  d.image_size = {};
  EXPECT_THROW(render_calibration_report(d), InputError);
}

}  // namespace
}  // namespace softpick
