#pragma once
// The optional feedback stage of GRASP: something that watches the fruit while
// the gripper closes and holds it (the stereo deformation monitor) and may ask
// for less pressure or abort the grasp. The picking cell calls it on every arm
// state (≈ the control rate) from the moment the valve is energised until the
// lift ends; it must return quickly (no I/O waits).
//
// With one on/off valve, "less pressure" is a short vent pulse (the pressure
// falls quickly while venting) followed by re-energising; the cell performs it.
#include <string>

namespace softpick {

enum class GraspPhase { closing, holding };
const char* to_string(GraspPhase p) noexcept;

struct GraspFeedbackContext {
  int fruit_id = 0;
  double diameter_mm = 0;
  double robot_time_s = 0;
  double since_valve_on_s = 0;  ///< time since the valve was energised
  GraspPhase phase = GraspPhase::closing;
  double since_closed_s = 0;  ///< time since the fingers are expected closed; < 0 while closing
};

enum class GraspFeedbackAction { keep, reduce_pressure, abort };
const char* to_string(GraspFeedbackAction a) noexcept;

struct GraspFeedbackDecision {
  GraspFeedbackAction action = GraspFeedbackAction::keep;
  std::string reason;  ///< logged with the action ("deformation 4.1 mm > 3.0 mm")
  /// reduce_pressure: how long to vent before inflating again [s]; 0: the cell's short default pulse.
  double vent_s = 0;
};

class GraspFeedback {
 public:
  virtual ~GraspFeedback() = default;
  /// A grasp starts (valve energised).
  virtual void begin(const GraspFeedbackContext& context) = 0;
  /// Called while closing and holding. Never throws into the cell: an exception
  /// is logged and treated as abort.
  virtual GraspFeedbackDecision update(const GraspFeedbackContext& context) = 0;
  /// The grasp ended (lifted, aborted or failed).
  virtual void end(const GraspFeedbackContext& context, const std::string& outcome) = 0;
  virtual std::string name() const = 0;
};

/// The default: no feedback stage.
class NoGraspFeedback final : public GraspFeedback {
 public:
  void begin(const GraspFeedbackContext&) override {}
  GraspFeedbackDecision update(const GraspFeedbackContext&) override { return {}; }
  void end(const GraspFeedbackContext&, const std::string&) override {}
  std::string name() const override { return "none"; }
};

}  // namespace softpick
