#pragma once
// The labels `softpick detect --learn DIR` learns a colour model from: DIR/labels.yaml
// names images in DIR and, per image, its fruit as circles by class:
//
//   images:
//     frame_000.png:
//       orange: [[312.5, 240.0, 38.0]]        # [u_px, v_px, radius_px] per fruit
//       lime: [[200.0, 310.0, 26.0], [420.0, 118.5, 24.0]]
//     empty_belt.png: {}                      # no fruit: all background
//
// Everything outside the circles (and a 4 px margin) counts as background, so
// every fruit in an image must be labelled. Class names are letters, digits, '_'
// and '-'. Image paths are relative to the labels file's folder.
#include <filesystem>
#include <vector>

#include "softpick/vision/colour_model.hpp"

namespace softpick {

struct LabelledImage {
  std::filesystem::path image;           ///< resolved against the labels file's folder
  std::vector<LabelledFruit> fruits;
};

/// Reads and validates a labels file. Throws ConfigError naming the file, the line,
/// the key (images.<image>.<class>) and what was expected: a missing file, no
/// images, a class name with other characters, a row that is not three finite
/// numbers, a radius ≤ 0, an unknown key at the top level.
std::vector<LabelledImage> load_training_labels(const std::filesystem::path& labels_file);

}  // namespace softpick
