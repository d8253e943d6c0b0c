#pragma once
// The simulated pneumatic soft gripper: the valve drives a pressure model, the
// pressure bends the fingers (a pressure → fingertip-closure table, the paper's
// "predictable bending with pressure"), and at the closure instant the fingers
// either capture the nearest fruit, miss it, or knock it.
//
// Everything here runs on the ROBOT clock (SimController::robot_time_s()), so
// the model is deterministic for a given sequence of commands and steps. The
// model is not thread-safe: SimCell serialises valve commands and steps.
//
// Geometry. The gripper axis is the tool z axis through the flange. The
// fingertips sit tool_length_m below the flange along that axis; that point is
// the "grasp point" (the TCP). A controller that plans grasps must use the same
// tool length (its TCP offset) or it will close above or below the fruit.
//
// Pressure. Inflating, the pressure rises toward supply_pressure_kpa as a first
// order system whose time constant makes it reach closed_fraction × supply
// exactly inflate_time_s after the inflate command (from vented); venting, it
// falls toward 0 and reaches open_fraction × supply vent_time_s after the vent
// command (from supply). "Closed" is pressure ≥ closed_fraction × supply; the
// fingers count as open again below open_fraction × supply (hysteresis, so one
// inflation is one grasp).
//
// Grasp at the closure instant (the first model step at which the gripper is
// closed; resolution one control cycle). With d = fruit centre − grasp point,
// along = d·z_tool (> 0: fruit centre below the fingertips) and perp = the
// distance of the centre from the axis:
//   captured  perp ≤ capture_radius_m, |along| ≤ height_tolerance_m, the
//             fruit fits between the open fingers and the pressure is enough
//             for the fingertips to reach it;
//   knocked   not captured and the closing fingers hit it: fingertips more than
//             the tolerance below mid-height (pushed into it), or within the
//             height tolerance but off-axis with the fingers overlapping it;
//   missed    otherwise (fingertips closed above the fruit's mid-height and slid
//             off, closed short of a small fruit, or nothing within reach;
//             fruit_id −1 when nothing was near).
// A captured fruit moves rigidly with the flange. It is released when the
// pressure falls so far that the fingertips no longer touch it (venting), or
// when the flange accelerates harder than max_hold_accel_m_s2 (it slips). It is
// damaged when the pressure while holding stays above the damage threshold for
// its diameter (small fruit tolerate less) for damage_dwell_s without a break:
// tissue bruises under sustained over-pressure, while a peak shorter than that
// (an on/off valve easing a grasp by pulses) is tolerated.
#include <Eigen/Geometry>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace softpick::sim {

/// A piecewise-linear monotone table y(x): x strictly increasing, y
/// non-decreasing; clamps outside the first and last x.
class MonotoneTable {
 public:
  struct Point {
    double x = 0;
    double y = 0;
  };
  /// Throws InputError naming `what` and the offending points when the table
  /// has fewer than two points, x is not strictly increasing, y decreases, or a
  /// value is not finite.
  MonotoneTable(std::vector<Point> points, std::string what);
  double operator()(double x) const;
  /// The smallest x with y(x) ≥ y (clamped to the table's x range).
  double inverse(double y) const;
  const std::vector<Point>& points() const noexcept { return points_; }

 private:
  std::vector<Point> points_;
};

struct SoftGripperParams {
  double supply_pressure_kpa = 50.0;  ///< regulator pressure, > 0 [kPa]
  double inflate_time_s = 0.150;      ///< inflate command → closed, > 0 [s]
  double vent_time_s = 0.100;         ///< vent command (from supply) → open, > 0 [s]
  double closed_fraction = 0.95;      ///< closed above this × supply, in (open_fraction, 1)
  double open_fraction = 0.05;        ///< open again below this × supply, in (0, closed_fraction)
  /// Flange → fingertip plane along the tool z axis [m]; the controller's TCP
  /// offset must match.
  double tool_length_m = 0.12;
  double open_radius_mm = 45.0;  ///< fingertip distance from the axis when vented [mm]
  /// Pressure [kPa] → inward fingertip displacement [mm]; monotone.
  std::vector<MonotoneTable::Point> closure_table{{0, 0}, {10, 6}, {20, 14}, {30, 22}, {40, 29}, {50, 35}};
  double capture_radius_m = 0.015;    ///< fruit centre to gripper axis, at closure [m]
  double height_tolerance_m = 0.012;  ///< fingertips to fruit mid-height, at closure [m]
  /// Fruit diameter [mm] → highest pressure it survives [kPa]; monotone. With
  /// one on/off valve a held fruit sees the full supply (50 kPa), so every fruit
  /// the scenes use (≥ 45 mm) survives it, while fruit under ~40 mm does not.
  std::vector<MonotoneTable::Point> damage_table{{30, 35}, {40, 48}, {45, 55}, {60, 70}, {80, 100}};
  double max_hold_accel_m_s2 = 30.0;  ///< a held fruit slips above this flange acceleration [m/s²]
  double damage_dwell_s = 0.2;  ///< over-pressure bruises once it lasts this long, ≥ 0 [s] (0: at once)
};

/// A fruit as the gripper sees it (the world's truth at this step).
struct GraspCandidate {
  int fruit_id = -1;
  Eigen::Vector3d centre_m = Eigen::Vector3d::Zero();  ///< base frame
  double diameter_m = 0;                               ///< across (what the fingers close on)
  double height_m = 0;                                 ///< vertical extent
};

enum class GraspOutcome { captured, missed, knocked };
const char* to_string(GraspOutcome o) noexcept;

struct GraspEvent {
  double time_s = 0;  ///< robot time of the closure
  GraspOutcome outcome = GraspOutcome::missed;
  int fruit_id = -1;  ///< the nearest fruit, −1 when none was within reach
  Eigen::Vector3d fruit_centre_m = Eigen::Vector3d::Zero();  ///< true centre at closure (if fruit_id ≥ 0)
  Eigen::Vector3d grasp_point_m = Eigen::Vector3d::Zero();   ///< fingertip point on the axis, from the true flange
  double perp_m = 0;   ///< centre to axis
  double along_m = 0;  ///< centre below the fingertips (+) / above (−)
  double pressure_kpa = 0;
};

enum class ReleaseCause { vented, slipped };
const char* to_string(ReleaseCause c) noexcept;

struct ReleaseEvent {
  double time_s = 0;
  int fruit_id = -1;
  Eigen::Vector3d fruit_centre_m = Eigen::Vector3d::Zero();  ///< where it was let go
  ReleaseCause cause = ReleaseCause::vented;
  bool damaged = false;
};

struct HeldFruit {
  GraspCandidate fruit;
  Eigen::Vector3d offset_in_flange_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d centre_m = Eigen::Vector3d::Zero();  ///< base frame, now
  double max_pressure_kpa = 0;
  /// Since when the pressure has been above the damage threshold; NaN while it is not.
  double over_pressure_since_s = std::numeric_limits<double>::quiet_NaN();
  bool damaged = false;
};

/// What one step produced (at most one closure and one release).
struct GripperStepResult {
  std::optional<GraspEvent> grasp;
  std::optional<ReleaseEvent> release;
};

class SoftGripper {
 public:
  /// Throws InputError naming the parameter and its value when one is out of range.
  explicit SoftGripper(SoftGripperParams params = {});

  /// The valve changed at robot time t_s (true = inflate). Commands must come in
  /// time order; one earlier than the last is clamped to it (the valve thread
  /// and the control thread race by at most a cycle).
  void command(bool inflate, double robot_time_s);

  /// Pressure at robot time t_s ≥ the last command [kPa].
  double pressure_kpa_at(double robot_time_s) const;
  /// Inward fingertip displacement at t_s [mm].
  double closure_mm_at(double robot_time_s) const;
  /// True when the pressure at t_s is at least closed_fraction × supply.
  bool is_closed_at(double robot_time_s) const;

  /// Advances the model to robot time t_s with the true flange pose and
  /// velocity there and the fruit that could be grasped (the world's truth).
  /// Times must not decrease.
  GripperStepResult step(double robot_time_s, const Eigen::Isometry3d& flange,
                         const Eigen::Vector3d& flange_velocity_m_s, std::span<const GraspCandidate> fruit);

  /// The fingertip point on the axis for a flange pose (the TCP).
  Eigen::Vector3d grasp_point(const Eigen::Isometry3d& flange) const;
  /// Lowest pressure at which the fingertips touch a fruit of this diameter [kPa].
  double contact_pressure_kpa(double diameter_m) const;
  /// Highest pressure a fruit of this diameter survives [kPa].
  double damage_pressure_kpa(double diameter_m) const;

  const std::optional<HeldFruit>& held() const noexcept { return held_; }
  const SoftGripperParams& params() const noexcept { return params_; }
  bool inflating() const noexcept { return inflating_; }

 private:
  GraspEvent evaluate_grasp(double t_s, const Eigen::Isometry3d& flange, std::span<const GraspCandidate> fruit,
                            double pressure_kpa);

  SoftGripperParams params_;
  MonotoneTable closure_;
  /// Tracks a held fruit's over-pressure and marks it damaged once it has lasted damage_dwell_s.
  void note_pressure(HeldFruit& held, double t_s, double pressure_kpa) const;
  MonotoneTable damage_;
  double tau_inflate_s_;
  double tau_vent_s_;
  // Pressure = target + (p0 − target)·exp(−(t − t0)/τ) since the last command.
  bool inflating_ = false;
  double command_time_s_ = 0;
  double pressure_at_command_kpa_ = 0;
  bool closed_latched_ = false;  // a closure was evaluated; re-armed when open again
  double last_step_s_ = 0;
  bool have_step_ = false;
  Eigen::Vector3d last_velocity_m_s_ = Eigen::Vector3d::Zero();
  std::optional<HeldFruit> held_;
};

}  // namespace softpick::sim
