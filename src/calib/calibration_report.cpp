// The calibration report image. Plain OpenCV drawing: the report must render on
// a headless cell PC with nothing but the libraries softpick already links.
#include "softpick/calib/calibration_report.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "softpick/core/atomic_file.hpp"
#include "softpick/core/errors.hpp"

namespace softpick {
namespace {

const cv::Scalar kWhite(255, 255, 255), kGrey(90, 90, 90), kGreen(60, 180, 60), kRed(40, 40, 220),
    kYellow(0, 220, 255), kText(30, 30, 30);

void put(cv::Mat& img, const std::string& text, cv::Point at, double scale = 0.45, cv::Scalar colour = kText) {
  cv::putText(img, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv::LINE_AA);
}

void draw_bars(cv::Mat roi, const CalibrationReportData& data) {
  roi.setTo(kWhite);
  const int n = static_cast<int>(data.views.size());
  double max_err = 0.05;
  for (const auto& v : data.views) max_err = std::max(max_err, v.rms_px);
  max_err *= 1.15;
  const int left = 50, right = 10, top = 40, bottom = 40;
  const int plot_w = roi.cols - left - right, plot_h = roi.rows - top - bottom;
  put(roi, data.title.empty() ? "reprojection error per view [px]" : data.title, {10, 18}, 0.5);
  put(roi, fmt::format("overall RMS {:.3f} px   green: kept   red: dropped   grey: board not found", data.overall_rms_px),
      {10, 34}, 0.4);
  cv::line(roi, {left, top}, {left, top + plot_h}, kText);
  cv::line(roi, {left, top + plot_h}, {left + plot_w, top + plot_h}, kText);
  for (int k = 0; k <= 4; ++k) {
    const double e = max_err * k / 4;
    const int y = top + plot_h - static_cast<int>(plot_h * k / 4.0);
    put(roi, fmt::format("{:.2f}", e), {4, y + 4}, 0.35);
    cv::line(roi, {left - 3, y}, {left, y}, kText);
  }
  if (data.overall_rms_px > 0) {
    const int y = top + plot_h - static_cast<int>(plot_h * data.overall_rms_px / max_err);
    cv::line(roi, {left, y}, {left + plot_w, y}, kYellow, 1, cv::LINE_AA);
  }
  if (n == 0) return;
  const double slot = static_cast<double>(plot_w) / n;
  for (int i = 0; i < n; ++i) {
    const auto& v = data.views[static_cast<std::size_t>(i)];
    const int x0 = left + static_cast<int>(i * slot + 0.15 * slot), x1 = left + static_cast<int>((i + 1) * slot - 0.15 * slot);
    const double e = v.detected_px.empty() ? max_err * 0.05 : std::max(0.0, v.rms_px);
    const int y = top + plot_h - static_cast<int>(plot_h * e / max_err);
    const cv::Scalar colour = v.detected_px.empty() ? kGrey : v.dropped ? kRed : kGreen;
    cv::rectangle(roi, {x0, y}, {std::max(x0 + 1, x1), top + plot_h}, colour, cv::FILLED);
    if (slot >= 14) put(roi, std::to_string(i), {x0, top + plot_h + 14}, 0.35);
  }
}

void draw_heat_map(cv::Mat roi, const CalibrationReportData& data) {
  // Corner density on a coarse grid, blurred, false-coloured: empty areas (where
  // the distortion estimate is an extrapolation) stay dark.
  const int cell = 8;
  cv::Mat counts = cv::Mat::zeros((roi.rows + cell - 1) / cell, (roi.cols + cell - 1) / cell, CV_32F);
  for (const auto& v : data.views)
    for (const auto& p : v.detected_px) {
      const int cx = std::clamp(static_cast<int>(p.x) / cell, 0, counts.cols - 1);
      const int cy = std::clamp(static_cast<int>(p.y) / cell, 0, counts.rows - 1);
      counts.at<float>(cy, cx) += 1.0f;
    }
  cv::GaussianBlur(counts, counts, {5, 5}, 1.0);
  double max_count = 0;
  cv::minMaxLoc(counts, nullptr, &max_count);
  cv::Mat grey;
  counts.convertTo(grey, CV_8U, max_count > 0 ? 255.0 / max_count : 0.0);
  cv::Mat big;
  cv::resize(grey, big, {counts.cols * cell, counts.rows * cell}, 0, 0, cv::INTER_LINEAR);
  cv::Mat coloured;
  cv::applyColorMap(big, coloured, cv::COLORMAP_JET);
  coloured(cv::Rect(0, 0, roi.cols, roi.rows)).copyTo(roi);
  put(roi, "corner coverage", {8, 18}, 0.5, kWhite);
}

void draw_residuals(cv::Mat roi, const CalibrationReportData& data) {
  roi.setTo(kWhite);
  double scale = data.residual_scale;
  if (scale <= 0) scale = data.overall_rms_px > 0 ? std::clamp(std::round(10.0 / data.overall_rms_px), 1.0, 1000.0) : 50.0;
  for (const auto& v : data.views) {
    if (v.reprojected_px.empty()) continue;
    for (std::size_t k = 0; k < v.detected_px.size(); ++k) {
      const cv::Point2f p = v.detected_px[k];
      const cv::Point2f d = (v.reprojected_px[k] - p) * static_cast<float>(scale);
      cv::circle(roi, p, 1, kGrey, cv::FILLED);
      cv::line(roi, p, p + d, v.dropped ? kRed : cv::Scalar(200, 80, 20), 1, cv::LINE_AA);
    }
  }
  put(roi, fmt::format("residuals (reprojected - detected) x{:g}", scale), {8, 18}, 0.5);
  cv::rectangle(roi, {0, 0}, {roi.cols - 1, roi.rows - 1}, kGrey);
}

}  // namespace

CalibrationReportData make_report_data(const std::vector<CalibrationView>& views,
                                       const IntrinsicsCalibrationResult& result, const CheckerboardSpec& spec,
                                       cv::Size image_size) {
  CalibrationReportData data;
  data.image_size = image_size;
  data.overall_rms_px = result.report.rms_px;
  std::map<std::string, std::size_t> kept;
  for (std::size_t i = 0; i < result.view_names.size(); ++i) kept[result.view_names[i]] = i;
  const PinholeCamera camera(result.intrinsics);
  for (std::size_t i = 0; i < views.size(); ++i) {
    ReportView rv;
    rv.name = views[i].name;
    rv.detected_px = views[i].corners_px;
    const auto it = kept.find(views[i].name);
    if (it != kept.end()) {
      rv.rms_px = result.report.per_view_errors_px.at(it->second);
      rv.reprojected_px = project_checkerboard(spec, camera, result.T_camera_board.at(it->second));
    } else {
      rv.dropped = true;
      if (i < result.initial_per_view_errors_px.size()) rv.rms_px = result.initial_per_view_errors_px[i];
    }
    data.views.push_back(std::move(rv));
  }
  return data;
}

cv::Mat render_calibration_report(const CalibrationReportData& data) {
  const int w = data.image_size.width, h = data.image_size.height;
  if (w <= 0 || h <= 0)
    throw InputError(fmt::format("calibration report: image size {}x{} px is empty", w, h));
  for (const auto& v : data.views)
    if (!v.reprojected_px.empty() && v.reprojected_px.size() != v.detected_px.size())
      throw InputError(fmt::format("calibration report: view '{}' has {} reprojected but {} detected corners", v.name,
                                   v.reprojected_px.size(), v.detected_px.size()));
  cv::Mat img(h + kReportBarsHeightPx, 2 * w, CV_8UC3, kWhite);
  draw_bars(img(cv::Rect(0, 0, 2 * w, kReportBarsHeightPx)), data);
  draw_heat_map(img(cv::Rect(0, kReportBarsHeightPx, w, h)), data);
  draw_residuals(img(cv::Rect(w, kReportBarsHeightPx, w, h)), data);
  return img;
}

void save_calibration_report(const std::filesystem::path& path, const CalibrationReportData& data) {
  const cv::Mat img = render_calibration_report(data);
  replace_file_atomically(path, [&](const std::filesystem::path& temp) {
    bool ok = false;
    try {
      ok = cv::imwrite(temp.string(), img);
    } catch (const cv::Exception& e) {
      throw Error(fmt::format("{}: cannot write the report image: {}", path.string(), e.what()));
    }
    if (!ok) throw Error(fmt::format("{}: cannot write the report image (is the suffix .png?)", path.string()));
  });
}

}  // namespace softpick
