#include "cli/cmd_detect_learn.hpp"

#include <fmt/format.h>

#include <iostream>
#include <opencv2/imgcodecs.hpp>

#include "softpick/config/cell_config.hpp"
#include "softpick/config/colour_model_file.hpp"
#include "softpick/config/training_labels.hpp"
#include "softpick/core/errors.hpp"
#include "softpick/vision/colour_model.hpp"
#include "softpick/vision/detection.hpp"

namespace softpick::cli {

int run_detect_learn(const LearnOptions& o) {
  namespace fs = std::filesystem;
  // The config may already name the model this run (re)writes: it is not loaded.
  const CellConfig config = load_cell_config(o.config.empty() ? default_config_path() : fs::path(o.config),
                                             ColourModelLoading::skip);
  const fs::path labels_file = fs::path(o.dir) / "labels.yaml";
  const std::vector<LabelledImage> labelled = load_training_labels(labels_file);

  std::vector<LabelledFrame> frames;
  std::vector<std::string> names;
  std::size_t fruit = 0;
  for (const LabelledImage& li : labelled) {
    const cv::Mat bgr = cv::imread(li.image.string(), cv::IMREAD_COLOR);
    if (bgr.empty())
      throw InputError(fmt::format("{}: cannot read image '{}' that {} names (missing, truncated or not an image)",
                                   li.image.string(), li.image.filename().string(), labels_file.string()));
    frames.push_back({li.image.filename().string(), bgr, li.fruits});
    names.push_back(li.image.filename().string());
    fruit += li.fruits.size();
  }
  const ColourModel model = learn_colour_model(frames);

  // The calibration folder is where the camera's calibration lives.
  const fs::path out = !o.out.empty()                          ? fs::path(o.out)
                       : !config.vision.colour_model_file.empty() ? config.vision.colour_model_file
                                                                  : config.camera.intrinsics_file.parent_path() /
                                                                        "colour_model.yaml";
  save_colour_model(out, model, names);

  std::cout << fmt::format("colour model: {} fruit classes from {} labelled fruit in {} images, {}x{} (r, g) bins\n",
                           model.classes().size(), fruit, frames.size(), model.bins(), model.bins());
  for (const auto& c : model.classes())
    std::cout << fmt::format("  {:<12} {:8.0f} px\n", c.name, cv::sum(c.counts)[0]);
  std::cout << fmt::format("  {:<12} {:8.0f} px\n", "background", cv::sum(model.background_counts())[0]);
  // How the detector does with it on the frames it was learned from (a first check;
  // judge it on other frames before relying on it).
  ChromaParams params = config.vision.chroma;
  params.colour_model = std::make_shared<const ColourModel>(model);
  std::size_t found = 0;
  for (const LabelledFrame& f : frames) found += detect_chroma(f.bgr, params).size();
  std::cout << fmt::format("on these images the detector finds {} fruit ({} labelled)\n", found, fruit);
  std::cout << fmt::format("saved {}\n", out.string());
  if (config.vision.colour_model_file.empty() || fs::weakly_canonical(config.vision.colour_model_file) !=
                                                     fs::weakly_canonical(out))
    std::cout << fmt::format("to use it, set vision.colour_model_file: {} in {}\n", out.string(), config.file.string());
  return 0;
}

}  // namespace softpick::cli
