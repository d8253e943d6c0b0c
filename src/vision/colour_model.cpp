#include "softpick/vision/colour_model.hpp"

#include <fmt/format.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <set>

#include "softpick/core/errors.hpp"

namespace softpick {
namespace {

void require_histogram(const cv::Mat& counts, int bins, const std::string& what) {
  if (counts.type() != CV_32F || counts.rows != bins || counts.cols != bins)
    throw InputError(fmt::format("colour model: {}: expected a {}x{} CV_32F histogram, got {}x{} type {}", what, bins,
                                 bins, counts.rows, counts.cols, cv::typeToString(counts.type())));
  for (int i = 0; i < bins; ++i)
    for (int j = 0; j < bins; ++j) {
      const float c = counts.at<float>(i, j);
      if (!std::isfinite(c) || c < 0)
        throw InputError(fmt::format("colour model: {}: bin ({}, {}) holds {}, expected a finite count >= 0", what,
                                     i, j, c));
    }
}

}  // namespace

ColourModel::ColourModel(int bins, int min_intensity, std::vector<ClassHistogram> classes, cv::Mat background_counts)
    : bins_(bins),
      min_intensity_(min_intensity),
      classes_(std::move(classes)),
      background_(std::move(background_counts)) {
  if (bins_ < 4 || bins_ > 256) throw InputError(fmt::format("colour model: bins must be in [4, 256], got {}", bins_));
  if (min_intensity_ < 0 || min_intensity_ > 765)
    throw InputError(fmt::format("colour model: min_intensity must be in [0, 765], got {}", min_intensity_));
  if (classes_.empty()) throw InputError("colour model: needs at least one fruit class");
  std::set<std::string> names;
  for (const auto& c : classes_) {
    if (c.name.empty()) throw InputError("colour model: a fruit class has an empty name");
    if (!names.insert(c.name).second)
      throw InputError(fmt::format("colour model: fruit class '{}' appears twice", c.name));
    require_histogram(c.counts, bins_, fmt::format("class '{}'", c.name));
  }
  require_histogram(background_, bins_, "background");
  // P(fruit | bin) = fruit / (fruit + background): the counts carry the priors (how
  // much of a frame is fruit). The pseudo-count keeps a bin seen a handful of
  // times from deciding alone; a bin never seen is background.
  constexpr float kPseudoCount = 1.0f;
  lut_.resize(static_cast<std::size_t>(bins_) * bins_);
  for (int i = 0; i < bins_; ++i)
    for (int j = 0; j < bins_; ++j) {
      float fruit = 0;
      for (const auto& c : classes_) fruit += c.counts.at<float>(i, j);
      const float p = fruit / (fruit + background_.at<float>(i, j) + kPseudoCount);
      lut_[static_cast<std::size_t>(i * bins_ + j)] = static_cast<std::uint8_t>(std::lround(255.0f * p));
    }
}

ColourModel learn_colour_model(const std::vector<LabelledFrame>& frames, const ColourModelLearning& learning) {
  if (frames.empty()) throw InputError("learn colour model: no labelled frames");
  if (!(learning.fruit_inset_px >= 0) || !(learning.background_margin_px >= 0) || !(learning.smoothing_bins >= 0))
    throw InputError(fmt::format("learn colour model: fruit_inset_px, background_margin_px and smoothing_bins must "
                                 "be >= 0, got {}, {}, {}", learning.fruit_inset_px, learning.background_margin_px,
                                 learning.smoothing_bins));
  const int bins = learning.bins;
  std::vector<ColourModel::ClassHistogram> classes;
  auto class_counts = [&](const std::string& name) -> cv::Mat& {
    for (auto& c : classes)
      if (c.name == name) return c.counts;
    classes.push_back({name, cv::Mat(bins, bins, CV_32F, cv::Scalar(0))});
    return classes.back().counts;
  };
  cv::Mat background(bins, bins, CV_32F, cv::Scalar(0));
  double fruit_pixels = 0;
  for (const LabelledFrame& frame : frames) {
    if (frame.bgr.empty() || frame.bgr.type() != CV_8UC3)
      throw InputError(fmt::format("learn colour model: {}: expected a non-empty 8-bit BGR image", frame.name));
    // Per pixel: the fruit whose inset circle holds it (its index + 1), 0 for
    // background, -1 for the ring around a fruit that counts as neither.
    cv::Mat owner(frame.bgr.size(), CV_16S, cv::Scalar(0));
    for (std::size_t k = 0; k < frame.fruits.size(); ++k) {
      const LabelledFruit& f = frame.fruits[k];
      if (!std::isfinite(f.centre_px.x) || !std::isfinite(f.centre_px.y) || !(f.radius_px > learning.fruit_inset_px))
        throw InputError(fmt::format("learn colour model: {}: fruit {} ('{}') needs a finite centre and a radius > "
                                     "{} px, got ({}, {}) radius {}", frame.name, k, f.fruit_class,
                                     learning.fruit_inset_px, f.centre_px.x, f.centre_px.y, f.radius_px));
      const double outer = f.radius_px + learning.background_margin_px, inner = f.radius_px - learning.fruit_inset_px;
      const int y0 = std::max(0, static_cast<int>(std::floor(f.centre_px.y - outer)));
      const int y1 = std::min(frame.bgr.rows - 1, static_cast<int>(std::ceil(f.centre_px.y + outer)));
      const int x0 = std::max(0, static_cast<int>(std::floor(f.centre_px.x - outer)));
      const int x1 = std::min(frame.bgr.cols - 1, static_cast<int>(std::ceil(f.centre_px.x + outer)));
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
          const double r = std::hypot(x - f.centre_px.x, y - f.centre_px.y);
          auto& o = owner.at<std::int16_t>(y, x);
          if (r <= inner && o == 0) o = static_cast<std::int16_t>(k + 1);
          else if (r <= outer && o <= 0) o = -1;
        }
    }
    for (int y = 0; y < frame.bgr.rows; ++y) {
      const auto* px = frame.bgr.ptr<cv::Vec3b>(y);
      const auto* own = owner.ptr<std::int16_t>(y);
      for (int x = 0; x < frame.bgr.cols; ++x) {
        const int b = px[x][0], g = px[x][1], r = px[x][2], s = b + g + r;
        if (own[x] < 0 || s < learning.min_intensity || s == 0) continue;
        const int br = std::min(bins - 1, r * bins / s), bg = std::min(bins - 1, g * bins / s);
        if (own[x] == 0) {
          background.at<float>(br, bg) += 1;
        } else {
          class_counts(frame.fruits[static_cast<std::size_t>(own[x] - 1)].fruit_class).at<float>(br, bg) += 1;
          ++fruit_pixels;
        }
      }
    }
  }
  if (fruit_pixels == 0) throw InputError("learn colour model: the labels hold no fruit pixels");
  if (learning.smoothing_bins > 0) {
    for (auto& c : classes) cv::GaussianBlur(c.counts, c.counts, cv::Size(0, 0), learning.smoothing_bins);
    cv::GaussianBlur(background, background, cv::Size(0, 0), learning.smoothing_bins);
  }
  return ColourModel(bins, learning.min_intensity, std::move(classes), std::move(background));
}

}  // namespace softpick
