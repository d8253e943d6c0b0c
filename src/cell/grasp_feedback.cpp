#include "softpick/cell/grasp_feedback.hpp"

namespace softpick {

const char* to_string(GraspPhase p) noexcept {
  switch (p) {
    case GraspPhase::closing: return "closing";
    case GraspPhase::holding: return "holding";
  }
  return "?";
}

const char* to_string(GraspFeedbackAction a) noexcept {
  switch (a) {
    case GraspFeedbackAction::keep: return "keep";
    case GraspFeedbackAction::reduce_pressure: return "reduce_pressure";
    case GraspFeedbackAction::abort: return "abort";
  }
  return "?";
}

}  // namespace softpick
