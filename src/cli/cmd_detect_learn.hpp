#pragma once
// `softpick detect --learn DIR`: learns the colour model from labelled frames
// (softpick/config/training_labels.hpp) and saves it (softpick/config/colour_model_file.hpp).
#include <string>

namespace softpick::cli {

struct LearnOptions {
  std::string dir;     ///< holds labels.yaml and the images it names
  std::string out;     ///< empty: vision.colour_model_file, else <calibration folder>/colour_model.yaml
  std::string config;  ///< empty: the default config
};

/// Returns the exit code (0 saved); throws InputError for bad labels or images.
int run_detect_learn(const LearnOptions& options);

}  // namespace softpick::cli
