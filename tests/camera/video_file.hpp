#pragma once
// A short MJPG AVI written with cv::VideoWriter, for the tests that need a video
// source but have no camera. Frame i is a uniform grey of level 20 + 10·i with a
// white square, so a decoded frame tells which one it is despite JPEG loss.
#include <cmath>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <optional>
#include <string>

namespace softpick::testing {

constexpr int kVideoWidthPx = 160;
constexpr int kVideoHeightPx = 120;

inline int video_frame_level(int i) { return 20 + 10 * i; }

/// Writes `frames` frames at `fps`; "" on success, else why it could not (the
/// caller skips the test: the writer depends on how OpenCV was built).
inline std::string write_test_video(const std::filesystem::path& path, int frames, double fps) {
  cv::VideoWriter writer;
  try {
    writer.open(path.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps, cv::Size(kVideoWidthPx, kVideoHeightPx));
  } catch (const cv::Exception& e) {
    return std::string("cv::VideoWriter threw: ") + e.what();
  }
  if (!writer.isOpened()) return "this OpenCV build cannot write MJPG AVI files";
  for (int i = 0; i < frames; ++i) {
    const int level = video_frame_level(i);
    cv::Mat frame(kVideoHeightPx, kVideoWidthPx, CV_8UC3, cv::Scalar(level, level, level));
    cv::rectangle(frame, cv::Rect(10, 10, 20, 20), cv::Scalar(255, 255, 255), cv::FILLED);
    writer.write(frame);
  }
  writer.release();
  return "";
}

/// Which frame a decoded image is (level of a pixel away from the square).
inline int video_frame_number(const cv::Mat& bgr) {
  const cv::Scalar mean = cv::mean(bgr(cv::Rect(80, 60, 40, 40)));
  return static_cast<int>(std::lround((mean[1] - 20.0) / 10.0));
}

}  // namespace softpick::testing
