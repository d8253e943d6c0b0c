#include "softpick/camera/stereo_camera.hpp"

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "softpick/camera/recorded_camera.hpp"
#include "softpick/core/errors.hpp"

namespace softpick {
namespace {

namespace fs = std::filesystem;

// One pair of image files, returned once.
class ImagePair final : public StereoCamera {
 public:
  ImagePair(const std::string& left, const std::string& right) : left_name_(left), right_name_(right) {
    left_ = read(left);
    right_ = read(right);
    if (left_.size() != right_.size())
      throw InputError(fmt::format("stereo pair: '{}' is {}x{} px but '{}' is {}x{} px", left, left_.cols, left_.rows,
                                   right, right_.cols, right_.rows));
  }
  std::optional<StereoFrame> grab(double) override {
    if (done_) return std::nullopt;
    done_ = true;
    return StereoFrame{left_, right_, 0.0, 0};
  }
  std::string describe() const override { return fmt::format("image pair {} | {}", left_name_, right_name_); }

 private:
  static cv::Mat read(const std::string& file) {
    const cv::Mat img = cv::imread(file, cv::IMREAD_COLOR);
    if (img.empty()) throw InputError(fmt::format("stereo pair: '{}' cannot be read as an image", file));
    return img;
  }
  std::string left_name_, right_name_;
  cv::Mat left_, right_;
  bool done_ = false;
};

}  // namespace

PairedCameras::PairedCameras(std::unique_ptr<Camera> left, std::unique_ptr<Camera> right, double max_skew_s)
    : left_(std::move(left)), right_(std::move(right)), max_skew_s_(max_skew_s) {
  if (!left_ || !right_) throw InputError("stereo camera: both cameras are required");
  if (!(max_skew_s_ > 0)) throw InputError(fmt::format("stereo camera: max_skew_s must be > 0, got {}", max_skew_s_));
}

std::optional<StereoFrame> PairedCameras::grab(double timeout_s) {
  using clock = std::chrono::steady_clock;
  const auto deadline = clock::now() + std::chrono::duration<double>(std::max(0.0, timeout_s));
  while (true) {
    const double left_budget = std::chrono::duration<double>(deadline - clock::now()).count();
    auto l = left_->grab(std::max(0.0, left_budget));
    if (!l) return std::nullopt;
    const double right_budget = std::chrono::duration<double>(deadline - clock::now()).count();
    auto r = right_->grab(std::max(0.0, right_budget));
    if (!r) return std::nullopt;
    if (l->bgr.size() != r->bgr.size())
      throw HardwareError(fmt::format("stereo camera: left frames are {}x{} px but right frames {}x{} px",
                                      l->bgr.cols, l->bgr.rows, r->bgr.cols, r->bgr.rows));
    // Two free-running cameras: a pair captured too far apart shows the fruit at
    // two instants; take the next one while the time lasts.
    if (std::abs(l->robot_time_s - r->robot_time_s) <= max_skew_s_)
      return StereoFrame{l->bgr, r->bgr, std::max(l->robot_time_s, r->robot_time_s), index_++};
    if (clock::now() >= deadline) return std::nullopt;
  }
}

std::string PairedCameras::describe() const {
  return fmt::format("stereo pair [{}] | [{}]", left_->describe(), right_->describe());
}

std::unique_ptr<StereoCamera> open_recorded_stereo(const std::string& left, const std::string& right) {
  std::error_code ec;
  for (const auto& p : {left, right})
    if (!fs::exists(p, ec)) throw InputError(fmt::format("stereo source '{}': no such file or folder", p));
  const bool left_dir = fs::is_directory(left, ec), right_dir = fs::is_directory(right, ec);
  if (left_dir != right_dir)
    throw InputError(fmt::format("stereo source: '{}' and '{}' must both be image files or both folders", left, right));
  if (!left_dir) return std::make_unique<ImagePair>(left, right);
  auto l = std::make_unique<RecordedCamera>(left);
  auto r = std::make_unique<RecordedCamera>(right, l->width_px(), l->height_px());
  if (l->frame_count() != r->frame_count())
    throw InputError(fmt::format("stereo source: '{}' holds {} images but '{}' holds {}: they are paired in order",
                                 left, l->frame_count(), right, r->frame_count()));
  // Recorded folders carry a made-up clock that is the same for both: no skew.
  return std::make_unique<PairedCameras>(std::move(l), std::move(r), 1e-6);
}

}  // namespace softpick
