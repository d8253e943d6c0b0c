#pragma once
// Segmentation of the object in the gripper (the paper's section III.B): a
// normalized-RGB (r = R/(R+G+B), g = G/(R+G+B)) 2-D histogram learned from a
// region of the first frame, back-projected into every new frame of both
// cameras, thresholded, then blob analysis keeps the object: the largest blob
// near the previous region, dropping small and distant blobs. Normalized RGB is
// "fairly immune to changes in lighting" (the paper), which matters on the
// shaded side of a round fruit.
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

namespace softpick::monitor {

struct BinTable;  // chromaticity binning (object_segmenter.cpp)

struct SegmenterOptions {
  int bins = 32;                   ///< per chromaticity axis
  double back_projection_threshold = 0.25;  ///< of the histogram's peak, (0, 1)
  double min_blob_fraction = 0.2;  ///< blobs smaller than this × the object's learned area are dropped
  double max_blob_distance = 0.5;  ///< blobs whose centre is further than this × the region's diagonal from it are dropped
  /// The frame is searched over the hint grown by this × its width and height on
  /// each side; only when the object is not there (or cut by the window's edge),
  /// over the whole frame.
  double search_margin = 0.25;
  double min_brightness = 20;      ///< pixels darker than this (R+G+B)/3 carry no chromaticity
};

/// The learned colour model of one object.
class ObjectSegmenter {
 public:
  /// Learns from `roi` of a BGR frame (the object, as given by --roi, the fruit
  /// detector or the user). Throws InputError when the region is empty or outside
  /// the image, or holds no bright enough pixel.
  ObjectSegmenter(const cv::Mat& bgr, const cv::Rect& roi, const SegmenterOptions& options = {});

  /// 8-bit mask (255 = object) of a BGR frame of the same camera or its partner,
  /// `hint` the region where the object was last seen (its bounding box is
  /// updated when found). Empty mask (all 0) when the object is not found.
  cv::Mat segment(const cv::Mat& bgr, cv::Rect& hint) const;
  /// The same into `mask` (its buffer reused when it has the frame's size).
  void segment(const cv::Mat& bgr, cv::Rect& hint, cv::Mat& mask) const;

  const cv::Mat& histogram() const noexcept { return histogram_; }  ///< CV_32F bins×bins, peak 1

 private:
  /// Blob analysis in `window`; true (mask and hint written) when the object is
  /// found whole in it (not cut by the window's edge).
  bool find(const cv::Mat& bgr, const cv::Rect& window, const cv::Rect& region, cv::Mat& mask, cv::Rect& hint) const;

  SegmenterOptions options_;
  cv::Mat histogram_;
  std::vector<unsigned char> is_object_;  ///< histogram_ ≥ threshold (255 / 0), (bins+1)² padded
  std::shared_ptr<const BinTable> table_;
  double learned_area_px_ = 0;
};

}  // namespace softpick::monitor
