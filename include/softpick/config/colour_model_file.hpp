#pragma once
// The colour model's file (softpick/vision/colour_model.hpp), as `softpick detect
// --learn` writes it into the calibration folder and vision.colour_model_file
// names it. Plain YAML, read with softpick's strict reader:
//
//   kind: softpick_colour_model
//   version: 1
//   bins: 32                 # per axis over r, g ∈ [0, 1]; row = r bin, column = g bin
//   min_intensity: 20        # R+G+B below which pixels were not counted
//   background: [[i, j, count], ...]   # the bins with any count (at least one row)
//   classes:
//     orange: [[i, j, count], ...]
//
// Counts are pixels per bin after smoothing; bins not listed hold 0.
#include <filesystem>
#include <string>
#include <vector>

#include "softpick/vision/colour_model.hpp"

namespace softpick {

/// Reads and validates a colour model. Throws CalibrationError naming the file,
/// the line, the key and what was expected: a missing or unreadable file, a wrong
/// kind or version, a bin index outside [0, bins), a count that is negative or
/// not finite, a bin listed twice, an unknown key, no class.
ColourModel load_colour_model(const std::filesystem::path& path);

/// Writes atomically (a temporary file renamed over `path`; missing folders are
/// created). `learned_from` (image names) goes into the header comment.
/// Throws softpick::Error naming the path when writing fails.
void save_colour_model(const std::filesystem::path& path, const ColourModel& model,
                       const std::vector<std::string>& learned_from = {});

}  // namespace softpick
