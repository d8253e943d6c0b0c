#pragma once
// Disparity of the object only: Konolige block matching (cv::StereoBM, the
// paper's) or semi-global matching (cv::StereoSGBM), computed inside the object's
// bounding box (padded by the disparity search range), not the whole frame, then
// masked by the segmentation. A left–right consistency check (the right-to-left
// disparity must agree within lr_tolerance_px) and the matcher's uniqueness test
// turn wrong matches into holes, never surface.
#include <memory>
#include <opencv2/core.hpp>

namespace softpick::monitor {

enum class Matcher { block_matching, semi_global };

struct DisparityOptions {
  Matcher matcher = Matcher::block_matching;
  int min_disparity_px = 0;
  int num_disparities_px = 64;  ///< search range, a multiple of 16
  int block_size_px = 11;       ///< odd
  int uniqueness_ratio = 10;    ///< [%]
  double lr_tolerance_px = 1.0; ///< < 0 turns the left–right check off
  int texture_threshold = 5;    ///< StereoBM only
  /// Object pixels closer than this to the left mask's outline get no disparity:
  /// a block straddling the outline matches the outline, and the outline of a
  /// round fruit is a different curve in each camera, so the disparity there is
  /// not the surface's [px]. < 0: half the block.
  int edge_margin_px = -1;
  /// > 0: search only this many disparities (a multiple of 16) of the range,
  /// placed by the masks: from a sixth below the offset of the two masks' boxes
  /// (the outline's disparity; the visible surface of a round object is nearer).
  /// Matching costs about in proportion; the range must still hold the object's
  /// depth span (a 70 mm fruit at 0.25 m spans 16 px at f = 400, 31 px at 800).
  /// 0: the whole range.
  int search_px = 0;
  /// Islands of matches smaller than this [px²] whose disparity differs from their
  /// surroundings by more than speckle_range_px are removed (cv::filterSpeckles): a
  /// few wrong matches that agree with each other pass both checks. < 0: the
  /// block's area; 0: no filter.
  int speckle_size_px = -1;
  int speckle_range_px = 1;
};

/// Full left-image-size CV_32F disparity [px]; +infinity where unknown (outside
/// the mask, failed checks), as public stereo benchmarks write it. `left_mask`
/// is the object's mask in the left rectified image, `right_mask` in the right
/// one (matches landing outside it are rejected). Images are rectified BGR or grey.
cv::Mat masked_disparity(const cv::Mat& left, const cv::Mat& right, const cv::Mat& left_mask,
                         const cv::Mat& right_mask, const DisparityOptions& options = {});

/// Throws InputError naming the option and its value when `options` cannot work
/// (search range not a positive multiple of 16, even or too small a block…).
void validate(const DisparityOptions& options);

/// masked_disparity for a stream of frames: keeps its matchers and buffers, so a
/// frame allocates nothing once the object's size settles. Not thread-safe.
class MaskedMatcher {
 public:
  explicit MaskedMatcher(const DisparityOptions& options = {});  ///< validates
  ~MaskedMatcher();
  MaskedMatcher(MaskedMatcher&&) noexcept;
  MaskedMatcher& operator=(MaskedMatcher&&) noexcept;

  /// As masked_disparity, into `disparity`: its buffer is reused when it has the
  /// left image's size and type and no other cv::Mat shares it.
  void compute(const cv::Mat& left, const cv::Mat& right, const cv::Mat& left_mask, const cv::Mat& right_mask,
               cv::Mat& disparity);
  const DisparityOptions& options() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace softpick::monitor
