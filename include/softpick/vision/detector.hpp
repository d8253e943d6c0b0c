#pragma once
// One entry point for detection, so every command detects with the same settings.
#include <filesystem>

#include "softpick/vision/detection.hpp"

namespace softpick {

struct DetectorSettings {
  DetectionMethod method = DetectionMethod::chroma;  ///< chroma works on real belts; threshold is the paper's
  ThresholdParams threshold;
  ChromaParams chroma;
  /// Where chroma.colour_model was loaded from (vision.colour_model_file); empty: none.
  std::filesystem::path colour_model_file;
};

/// Runs the configured method on a BGR frame. Throws InputError for an empty frame
/// or one that is not 8-bit with 3 channels.
std::vector<DetectedFruit> detect_fruit(const cv::Mat& bgr, const DetectorSettings& settings);

}  // namespace softpick
