#pragma once
// The calibration report image (PNG), what a user looks at before accepting a
// calibration:
//   top:          per-view reprojection-error bars (RMS px; dropped views red,
//                 with their error from the first calibration)
//   bottom left:  coverage heat-map of every detected corner over the image
//   bottom right: the residual vectors (reprojected − detected), magnified
// Layout: width 2·W, height H + kReportBarsHeightPx for W × H camera images.
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "softpick/calib/checkerboard.hpp"
#include "softpick/calib/intrinsics_calibration.hpp"

namespace softpick {

inline constexpr int kReportBarsHeightPx = 300;

struct ReportView {
  std::string name;
  std::vector<cv::Point2f> detected_px;     ///< empty: board not found
  std::vector<cv::Point2f> reprojected_px;  ///< same size as detected_px, or empty (dropped view)
  double rms_px = -1;                       ///< < 0: unknown
  bool dropped = false;
};

struct CalibrationReportData {
  cv::Size image_size;
  std::vector<ReportView> views;
  double overall_rms_px = -1;
  std::string title;  ///< first line of the bar chart
  /// Residual vectors are drawn this many times their length; ≤ 0: chosen so a
  /// residual of the RMS size is 10 px long.
  double residual_scale = 0;
};

/// The report data of an intrinsics calibration: every input view (input order)
/// with its reprojection through the calibrated camera (views kept) or its error
/// from the first calibration (views dropped as outliers).
CalibrationReportData make_report_data(const std::vector<CalibrationView>& views,
                                       const IntrinsicsCalibrationResult& result, const CheckerboardSpec& spec,
                                       cv::Size image_size);

/// Draws the report (CV_8UC3, 2·W × (H + kReportBarsHeightPx)). Throws InputError
/// for an empty image size or a view whose reprojection count differs from its
/// detection count (naming the view).
cv::Mat render_calibration_report(const CalibrationReportData& data);

/// Renders and writes the report as PNG atomically (folders created). Throws
/// softpick::Error naming the path when it cannot be written.
void save_calibration_report(const std::filesystem::path& path, const CalibrationReportData& data);

}  // namespace softpick
