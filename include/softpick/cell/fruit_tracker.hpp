#pragma once
// Tracks fruit across frames in the base frame: one constant-velocity Kalman
// filter per fruit over (x, y, vx, vy) — the fruit-grasping paper's proposal for
// a moving belt — with greedy nearest-neighbour association inside a gate.
//
// The camera is on the arm, so a fruit is only observed while the arm looks at
// the belt. A track therefore counts a miss only for a frame in which it should
// have been visible (the caller's `in_view` predicate); out of view it coasts
// on its velocity until it passes the downstream end of the pick window.
//
// Attempted tracks are kept, so the same fruit is recognised and never offered
// twice. A fruit that was grasped is gone and never seen again; one that is seen
// again where it was (min_hits frames after the attempt: the grasp missed it, or
// knocked it a little) is offered once more, up to max attempts in all.
#include <Eigen/Core>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "softpick/config/cell_config.hpp"

namespace softpick {

/// Grasp attempts per fruit, for the live cell and dry-run alike: the first, and
/// one retry of a fruit seen again after a missed grasp.
constexpr int kDefaultMaxAttemptsPerFruit = 2;

/// One localised detection of a frame.
struct FruitObservation {
  Eigen::Vector3d position_m{0, 0, 0};  ///< fruit centre, base frame (from FruitLocalizer)
  Eigen::Vector2d pixel{0, 0};          ///< centroid [px]
  double diameter_mm = 0;               ///< measured diameter
  double score = 0;                     ///< detector confidence [0, 1]
};

struct FruitTrack {
  int id = 0;                            ///< unique per tracker, from 1
  Eigen::Vector4d state{0, 0, 0, 0};     ///< x, y [m], vx, vy [m/s] at last_update_s
  Eigen::Matrix4d covariance = Eigen::Matrix4d::Identity();
  double z_m = 0;                        ///< mean measured centre height [m]
  double diameter_mm = 0;                ///< mean measured diameter
  double first_seen_s = 0, last_update_s = 0;  ///< robot time
  int hits = 0;                          ///< frames with an associated detection
  int missed = 0;                        ///< consecutive in-view frames without one
  int attempts = 0;                      ///< grasp attempts made on it
  int hits_at_last_attempt = 0;          ///< `hits` when the last attempt was made
  Eigen::Vector2d last_pixel{0, 0};
  FruitObservation last_observation;

  /// Predicted centre at robot time t_s (z = z_m).
  Eigen::Vector3d position_at(double t_s) const;
  Eigen::Vector2d velocity_m_s() const { return state.tail<2>(); }
  /// 1-σ velocity uncertainty (the larger of the two axes) [m/s].
  double velocity_sigma_m_s() const;
  /// 1-σ position uncertainty (sqrt of the largest eigenvalue of the predicted xy covariance) [m].
  double position_sigma_at(double t_s, double process_noise_m_s2) const;
};

class FruitTracker {
 public:
  /// Throws InputError on non-positive noise or gate.
  FruitTracker(TrackingConfig config, double window_min_x_m, double window_max_x_m,
               int max_attempts = kDefaultMaxAttemptsPerFruit);

  /// Folds in the detections of one frame captured at robot time t_s (non-decreasing).
  /// `in_view(p)` says whether a base-frame point was inside that frame (for misses).
  /// Returns the ids of the tracks each observation was assigned to (same order).
  std::vector<int> update(double t_s, const std::vector<FruitObservation>& observations,
                          const std::function<bool(const Eigen::Vector3d&)>& in_view);
  /// Drops tracks whose prediction at t_s is past the downstream end of the window.
  void prune(double t_s);

  const std::vector<FruitTrack>& tracks() const noexcept { return tracks_; }
  const FruitTrack* find(int id) const;
  /// Tracks that may be picked: confirmed (≥ min_hits), velocity known, inside the
  /// window at t_s, and either never attempted or seen again (≥ min_hits frames)
  /// since the last attempt with attempts < max.
  std::vector<const FruitTrack*> pickable(double t_s) const;
  /// Records an attempt on the track: it is offered again only if seen again.
  void mark_attempted(int id);
  const TrackingConfig& config() const noexcept { return config_; }
  /// The belt's velocity, estimated from the well-established tracks (all fruit
  /// ride the same belt), and its 1-σ uncertainty; nullopt until there is one.
  /// New tracks start from it, so on a known belt a fruit is pickable after
  /// min_hits frames instead of the many a cold velocity estimate needs.
  std::optional<Eigen::Vector2d> belt_velocity() const noexcept { return belt_velocity_; }
  double belt_velocity_sigma_m_s() const noexcept { return belt_sigma_m_s_; }

 private:
  void update_belt_estimate();
  std::optional<Eigen::Vector2d> belt_velocity_;
  double belt_sigma_m_s_ = 0;
  TrackingConfig config_;
  double window_min_x_m_, window_max_x_m_;
  int max_attempts_;
  int next_id_ = 1;
  std::vector<FruitTrack> tracks_;
};

}  // namespace softpick
