#pragma once
// What the cell does with one frame, shared by `softpick run` and `softpick
// dry-run` so both detect, localise, track and plan identically: detect the
// fruit, back-project each centroid with the fixed-height model using the
// flange pose at the frame's capture instant, fold the observations into the
// tracker and choose a grasp among the pickable tracks.
#include <Eigen/Geometry>
#include <optional>
#include <vector>

#include "softpick/camera/camera.hpp"
#include "softpick/cell/fruit_tracker.hpp"
#include "softpick/cell/grasp_planner.hpp"
#include "softpick/config/cell_config.hpp"
#include "softpick/vision/detector.hpp"
#include "softpick/vision/fruit_localizer.hpp"

namespace softpick {

struct FrameResult {
  double robot_time_s = 0;                     ///< capture instant
  Eigen::Isometry3d T_base_flange = Eigen::Isometry3d::Identity();  ///< at capture
  std::vector<DetectedFruit> detections;
  std::vector<std::optional<FruitObservation>> observations;  ///< per detection; nullopt: could not be localised
  std::vector<int> track_ids;                  ///< per detection; 0 when not localised
  std::vector<std::string> localisation_errors;///< one per detection not localised (border, geometry)
  std::optional<GraspPlan> plan;               ///< the chosen grasp, if any
  std::vector<PlanRejection> rejections;
  /// Detections cut by the upstream image border: fruit coming into view.
  int entering = 0;
  /// Why the pipeline held back a plan it had (waiting for an entering fruit), "" when it did not.
  std::string hold;
  double detect_s = 0, localise_s = 0, track_s = 0, plan_s = 0;  ///< compute time per stage [s]
};

class FramePipeline {
 public:
  /// The tracker's window and attempts come from the picking config.
  FramePipeline(const CellConfig& config, FruitLocalizer localizer, int max_attempts = kDefaultMaxAttemptsPerFruit);

  /// Detects, localises and tracks (no planning).
  FrameResult perceive(const cv::Mat& bgr, double robot_time_s, const Eigen::Isometry3d& T_base_flange);
  /// Chooses a grasp among the pickable tracks, starting at now_s from `from`.
  /// On a moving belt, while a fruit is coming into view, the plan is held back
  /// (result.plan empty, result.hold says why) for up to entering_hold_s from the
  /// first such frame, as long as the chosen fruit stays pickable after the wait.
  void plan(FrameResult& result, double now_s, const Eigen::Isometry3d& from);

  /// Whether a base-frame point projects inside the frame taken from T_base_flange.
  bool in_view(const Eigen::Vector3d& p_base_m, const Eigen::Isometry3d& T_base_flange, double margin_px = 10) const;

  /// The pixel of a round fruit's centre, from its silhouette's centroid and its
  /// centre (camera frame) and radius: removes the perspective shift off-axis.
  Eigen::Vector2d centre_pixel(const Eigen::Vector2d& silhouette_px, const Eigen::Vector3d& centre_camera_m,
                               double radius_m) const;
  /// A detection cut by the image border (its centroid is not the fruit's).
  bool touches_border(const DetectedFruit& d) const;

  FruitTracker& tracker() noexcept { return tracker_; }
  const FruitTracker& tracker() const noexcept { return tracker_; }
  const GraspPlanner& planner() const noexcept { return planner_; }
  const FruitLocalizer& localizer() const noexcept { return localizer_; }

 private:
  DetectorSettings detector_;
  FruitLocalizer localizer_;
  FruitTracker tracker_;
  GraspPlanner planner_;
  int width_px_, height_px_;
  double entering_hold_s_;
  Eigen::Vector2d belt_prior_m_s_;
  std::optional<double> hold_since_s_;  ///< robot time of the first held frame since the last plan
  /// The belt's direction of travel in the image at its centre, seen from
  /// T_base_flange (unit, px); nullopt on a still belt or when it cannot be projected.
  std::optional<Eigen::Vector2d> belt_direction_px(const Eigen::Isometry3d& T_base_flange) const;
  /// Whether a border-cut detection is cut by the border the belt brings fruit in over.
  bool is_entering(const DetectedFruit& d, const Eigen::Vector2d& belt_px) const;
  /// Whether the chosen plan should wait for a fruit coming into view (sets result.hold).
  bool hold_for_entering(FrameResult& result, double now_s, const Eigen::Isometry3d& from);
};

/// Loads intrinsics and hand–eye named by the config and builds the localiser.
/// Throws CalibrationError naming the file and key.
FruitLocalizer localizer_from_config(const CellConfig& config);

}  // namespace softpick
