#include "softpick/monitor/deformation_monitor.hpp"

#include <fmt/format.h>

#include "softpick/core/errors.hpp"

namespace softpick::monitor {
namespace {

/// Detaches `m` from its buffer when someone else (a frame the caller kept) still
/// shares it, so the next write cannot change their copy.
void unshare(cv::Mat& m) {
  if (m.u != nullptr && m.u->refcount > 1) m.release();
}

}  // namespace

DeformationMonitor::DeformationMonitor(StereoRectifier rectifier, const cv::Rect& roi, MonitorOptions options)
    : rectifier_(std::move(rectifier)), roi_(roi), options_(std::move(options)), matcher_(options_.disparity) {
  validate(rectifier_.geometry);
  if (roi.width <= 0 || roi.height <= 0)
    throw InputError(fmt::format("monitor: the object's region ({}, {}) {}×{} px is empty", roi.x, roi.y, roi.width,
                                 roi.height));
}

void DeformationMonitor::reset_reference() { reference_.reset(); }

MonitorFrame DeformationMonitor::process(const cv::Mat& left_bgr, const cv::Mat& right_bgr, double time_s) {
  for (cv::Mat* m : {&left_rect_, &right_rect_, &left_mask_, &right_mask_, &disparity_}) unshare(*m);
  rectifier_.rectify(left_bgr, right_bgr, left_rect_, right_rect_);
  if (!segmenter_) {
    // Colour is colour before and after rectification: learn on the raw frame the
    // region was drawn on; the region seeds both hints. In the right image the
    // object lies somewhere along the same rows, one disparity of the search range
    // to the left: the first right hint spans them all.
    segmenter_.emplace(left_bgr, roi_, options_.segmentation);
    left_hint_ = roi_;
    const int far = options_.disparity.min_disparity_px;
    const int near = far + options_.disparity.num_disparities_px - 1;
    right_hint_ = cv::Rect(roi_.x - near, roi_.y, roi_.width + near - far, roi_.height);
  }
  segmenter_->segment(left_rect_, left_hint_, left_mask_);
  segmenter_->segment(right_rect_, right_hint_, right_mask_);
  matcher_.compute(left_rect_, right_rect_, left_mask_, right_mask_, disparity_);

  MonitorFrame out;
  out.left_rect = left_rect_;
  out.right_rect = right_rect_;
  out.left_mask = left_mask_;
  out.right_mask = right_mask_;
  out.disparity = disparity_;
  out.mesh = build_surface_mesh(disparity_, left_mask_, rectifier_.geometry, options_.T_gripper_rect, options_.mesh);
  if (!reference_ && !out.mesh.faces.empty()) reference_ = out.mesh;
  if (reference_) {
    out.measures = compare_to_reference(*reference_, out.mesh);
    out.measures->frame = frame_;
    out.measures->time_s = time_s;
  }
  ++frame_;
  return out;
}

}  // namespace softpick::monitor
