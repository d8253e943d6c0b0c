#pragma once
// Fruit detection in a colour (BGR) frame.
//   threshold: the fruit-grasping paper's section 3.3, exactly (largest region only).
//   chroma:    normalized-chromaticity segmentation against the belt with an automatic
//              threshold (or, with a learned colour model, histogram back-projection);
//              every fruit, touching fruit split; robust to lighting changes, and under
//              a hard light the fruit's shadowed side is kept (see ChromaParams).
#include <opencv2/core.hpp>
#include <memory>
#include <string>
#include <vector>

namespace softpick {

class ColourModel;  // softpick/vision/colour_model.hpp

struct DetectedFruit {
  double u_px = 0, v_px = 0;  ///< sub-pixel centroid (image moments)
  int area_px = 0;            ///< pixels in the region
  cv::Rect bbox;              ///< bounding box [px]
  double diameter_px = 0;     ///< equivalent diameter sqrt(4·area/π) [px]
  double score = 0;           ///< confidence in [0, 1]
  std::vector<cv::Point> contour;
};

struct ThresholdParams {
  int blur_kernel_px = 5;     ///< Gaussian kernel, odd
  int threshold = 135;        ///< fixed grey threshold [0, 255] (the paper's value)
  int open_kernel_px = 5;     ///< elliptical opening kernel, odd
};

struct ChromaParams {
  int min_area_px = 150;               ///< blobs below this are noise [px, full resolution]
  int max_area_px = 200000;            ///< blobs above this are not a single fruit [px]
  bool split_touching = true;          ///< distance-transform + watershed split
  /// Seed peaks ≥ ratio·max distance in the blob (0, 1); lower ratios down to 0.25 are
  /// tried when this one gives a single seed.
  double split_min_peak_ratio = 0.55;
  /// Elliptical opening, odd, in full-resolution px; applied as (k/2)|1 on the 2×2-
  /// averaged image the segmentation runs on (5 → 3).
  int open_kernel_px = 5;
  /// Belt colour in normalized chromaticity (r, g) = (R, G)/(R+G+B); negative →
  /// estimated from the frame (the dominant chromaticity).
  double belt_r = -1, belt_g = -1;
  /// Minimum chroma distance to the belt accepted by the automatic (Otsu) threshold.
  double min_chroma_distance = 0.04;
  /// Belt direction in the image [px/px], for pick priority (most downstream first).
  double belt_dir_u = 1.0, belt_dir_v = 0.0;
  /// Blobs with solidity (area / convex-hull area) below this are treated as several
  /// touching fruit and split; one ellipse scores ≈ 0.97, two touching discs ≈ 0.88.
  double split_max_solidity = 0.93;
  /// Pixels darker than this fraction of the belt's intensity (R+G+B) are never fruit
  /// on their own: their chromaticity is noisier, and dark stains (mud, bruised
  /// leaves) can share a fruit's hue. A ratio, so global brightness changes cancel out.
  double min_relative_intensity = 0.5;
  /// Under a hard light a fruit's far side gets only the ambient light: far darker
  /// than the belt, but of the fruit's own hue (chromaticity does not depend on how
  /// much light arrives). Pixels between this fraction of the belt's intensity and
  /// min_relative_intensity are kept when their chromaticity is a fruit's and they
  /// join a lit part of one (hysteresis): a shadowed side is, a dark stain alone is
  /// not, and a fruit's cast shadow on the belt keeps the belt's chromaticity. A
  /// value ≥ min_relative_intensity turns this off.
  double shadow_relative_intensity = 0.08;
  /// Where one side of a fruit borders darkness (its own shadowed side too dark to
  /// segment, its cast shadow), fit an ellipse to the rest of its outline, the part
  /// against lit background, and take the fruit as its pixels plus that ellipse:
  /// the centroid is then the fruit's centre, not its lit part's.
  bool complete_shadowed = true;
  /// Share of a fruit's outline that must border darkness before it is completed.
  double completion_min_dark_fraction = 0.15;
  /// A learned colour model (softpick detect --learn): when set, a pixel is fruit by
  /// histogram back-projection of its chromaticity, P(fruit | r, g) ≥ 0.5, instead
  /// of by its chroma distance to the belt. Shared, read-only.
  std::shared_ptr<const ColourModel> colour_model;
  /// Pixels within this chroma distance of neutral grey (1/3, 1/3) and not bright
  /// (below twice the belt's intensity) are background: rails, floor, grey stains.
  double grey_chroma_limit = 0.04;
  /// Chroma distances are saturated at this value before Otsu's threshold, so that a
  /// few very saturated fruit cannot pull the threshold above paler fruit.
  double saturation_distance = 0.15;
  /// Fruit whose score is below this are dropped (the score is defined at detect_chroma).
  double min_score = 0.2;
};

/// What detect_chroma measured on a frame, for logs and diagnostics.
struct ChromaStats {
  double belt_r = 0, belt_g = 0;     ///< belt chromaticity used (estimated or given)
  double belt_intensity = 0;         ///< typical R+G+B of lit belt pixels [0, 765] (shadows left out)
  double threshold = 0;              ///< chroma distance threshold applied
  double otsu_threshold = 0;         ///< Otsu's value before clamping
  int blobs = 0;                     ///< connected components before splitting/filters
  int splits = 0;                    ///< blobs split into several fruit
  int completed = 0;                 ///< fruit completed by an ellipse where one side was dark
};

enum class DetectionMethod { threshold, chroma };

DetectionMethod parse_detection_method(const std::string& name);  ///< throws InputError
std::string to_string(DetectionMethod m);

/// The paper's pipeline: at most one fruit (the largest region). score is the region's
/// solidity (area / convex-hull area). Throws InputError for an empty or non-CV_8UC3
/// image or even/non-positive kernel sizes.
std::vector<DetectedFruit> detect_threshold(const cv::Mat& bgr, const ThresholdParams& params);

/// Every fruit, sorted by pick priority (most downstream along the belt first).
/// score = product of three terms in [0, 1]: solidity (0.75 → 0, 0.95 → 1), fill of
/// the outline (pixels / outline area; 0.6 → 0, 0.9 → 1: rejects rings such as the
/// soft edge of a dark stain) and chroma contrast (mean distance t → 0, 2t → 1; with
/// a colour model mean P(fruit) 0.5 → 0, 0.8 → 1).
/// Segmentation runs on a 2×2-averaged copy (less noise, 4× fewer pixels); each
/// fruit's mask, centroid, area and contour are then measured at full resolution.
/// Under a hard light a fruit's shadowed side is kept (shadow_relative_intensity)
/// and, where it stays too dark, completed (complete_shadowed): area, diameter,
/// box and contour are then the completed fruit's.
/// Throws InputError for an empty or non-CV_8UC3 image or invalid params (values named).
std::vector<DetectedFruit> detect_chroma(const cv::Mat& bgr, const ChromaParams& params);
/// Same, also reporting what was measured (stats must not be null).
std::vector<DetectedFruit> detect_chroma(const cv::Mat& bgr, const ChromaParams& params,
                                         ChromaStats* stats);

/// Draws contour, centroid cross, index and size (equivalent diameter [px]) of every
/// fruit onto `bgr`; the index is the position in `fruits` (pick order). Throws
/// InputError unless `bgr` is a non-empty CV_8UC3 image.
void annotate_detections(cv::Mat& bgr, const std::vector<DetectedFruit>& fruits);

}  // namespace softpick
