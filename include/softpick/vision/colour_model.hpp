#pragma once
// A learned colour model of the fruit and of everything else in view: 2-D
// histograms of normalized chromaticity (r, g) = (R, G)/(R+G+B), one per fruit
// class and one for the background (belt, its shadows, rails, floor, leaves,
// stains), counted over labelled frames. Back-projected, it gives a pixel the
// probability that its chromaticity is fruit's: the stereo paper's normalized-RGB
// histogram back-projection, chosen there because it "is fairly immune to
// changes in lighting". Learned from frames lit the way the cell is (a hard light
// included), it knows a fruit's shadowed side and a cast shadow on the belt apart.
//
// `softpick detect --learn DIR` learns one and saves it in the calibration folder
// (softpick/config/colour_model_file.hpp); vision.colour_model_file makes the
// chroma detector use it (ChromaParams::colour_model).
#include <algorithm>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace softpick {

/// A fruit in a labelled frame: a circle around it [px].
struct LabelledFruit {
  std::string fruit_class;  ///< its class (orange, lime, …): one histogram per class
  cv::Point2d centre_px;
  double radius_px = 0;
};

struct LabelledFrame {
  std::string name;   ///< for messages (the image's file name)
  cv::Mat bgr;        ///< CV_8UC3
  std::vector<LabelledFruit> fruits;
};

struct ColourModelLearning {
  int bins = 32;                     ///< per axis over r, g ∈ [0, 1]: 1/32 ≈ 0.03 wide
  int min_intensity = 20;            ///< darker pixels (R+G+B) have no usable chromaticity
  double fruit_inset_px = 2.0;       ///< fruit pixels: inside the circle shrunk by this (the edge mixes colours)
  double background_margin_px = 4.0; ///< background pixels: outside every circle grown by this
  /// Gaussian σ smoothing the histograms [bins]: a few frames do not fill every bin.
  double smoothing_bins = 0.7;
};

class ColourModel {
 public:
  struct ClassHistogram {
    std::string name;
    cv::Mat counts;  ///< CV_32F, bins × bins: pixels per (r, g) bin, row = r bin, column = g bin
  };

  /// Validates and precomputes the back-projection table. Throws InputError when
  /// bins is outside [4, 256], min_intensity outside [0, 765], there is no class,
  /// a class name is empty or repeated, or a histogram is not bins × bins CV_32F of
  /// finite counts ≥ 0 (the message names the class).
  ColourModel(int bins, int min_intensity, std::vector<ClassHistogram> classes, cv::Mat background_counts);

  int bins() const noexcept { return bins_; }
  int min_intensity() const noexcept { return min_intensity_; }
  const std::vector<ClassHistogram>& classes() const noexcept { return classes_; }
  const cv::Mat& background_counts() const noexcept { return background_; }

  /// 255 · P(fruit | r, g) for a pixel's channels: the fruit classes' counts over all
  /// counts in its bin (a bin nothing was learned in is background); 0 below
  /// min_intensity.
  std::uint8_t fruit_probability8(int b, int g, int r) const {
    const int s = b + g + r;
    if (s < min_intensity_ || s <= 0) return 0;
    const int br = std::min(bins_ - 1, r * bins_ / s), bg = std::min(bins_ - 1, g * bins_ / s);
    return lut_[static_cast<std::size_t>(br * bins_ + bg)];
  }

 private:
  int bins_;
  int min_intensity_;
  std::vector<ClassHistogram> classes_;
  cv::Mat background_;
  std::vector<std::uint8_t> lut_;  ///< bins × bins, 255 · P(fruit | bin)
};

/// Counts every labelled frame's pixels: inside a fruit's (inset) circle into its
/// class, outside all (grown) circles into the background, the ring between into
/// neither; then smooths. Throws InputError naming the frame for an empty or
/// non-CV_8UC3 image, a label with a non-finite centre or a radius ≤ fruit_inset_px,
/// no frames, or no fruit pixels at all; and for invalid learning parameters.
ColourModel learn_colour_model(const std::vector<LabelledFrame>& frames, const ColourModelLearning& learning = {});

}  // namespace softpick
