#pragma once
// The picking cell: the state machine of the conveyor picking loop
// (init → detect → back-project → plan → grasp → place → loop, with recover,
// fault and stopping), driving the arm, the valve and the camera it is given.
//
// It knows the world only through its roles: frames from the Camera, the arm's
// state from the Arm's reader (and the pose history), nothing else — on the
// simulated cell exactly as on a real one.
//
// Safety: on every fault path and on stop the arm is stopped and the valve put
// in its configured safe state before anything else; then the cell either
// recovers (camera frame missing or stale, link lost and back, protective stop
// cleared, a refused target: skip it) or stops (valve error, too many
// recoveries, protective stop not cleared within recover_timeout_s).
#include <atomic>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "softpick/arm/arm.hpp"
#include "softpick/arm/pose_history.hpp"
#include "softpick/camera/camera.hpp"
#include "softpick/cell/cell_state.hpp"
#include "softpick/cell/frame_pipeline.hpp"
#include "softpick/cell/grasp_feedback.hpp"
#include "softpick/cell/pick_log.hpp"
#include "softpick/config/cell_config.hpp"
#include "softpick/gripper/valve.hpp"

namespace softpick {

class SessionRecorder;

struct RunLimits {
  std::optional<int> picks;        ///< stop after this many attempts
  std::optional<double> duration_s;///< stop after this long (wall clock)
};

struct RunSummary {
  int picks_attempted = 0;
  int picks_succeeded = 0;         ///< attempts not contradicted by the camera (the fruit was not seen again)
  int picks_verified_missed = 0;   ///< attempts after which the fruit was seen again where it was
  double success_rate = 0;         ///< succeeded / attempted
  double duration_s = 0;           ///< wall time of the loop (after INIT)
  double picks_per_min = 0;        ///< succeeded per minute
  double cycle_s_median = 0;       ///< median attempt start → next attempt start (NaN with < 2)
  double ideal_cycle_s_median = 0; ///< median of the plans' ideal cycle (limits only)
  double frame_to_command_ms_p50 = 0, frame_to_command_ms_p99 = 0;  ///< frame capture → first motion command
  int recoveries = 0;
  int frames = 0, frames_stale = 0, frames_missing = 0, plans_rejected = 0;
  std::string stop_reason;         ///< why the loop ended
  bool fault = false;              ///< ended in FAULT
};

struct PickingCellOptions {
  std::filesystem::path pick_log_file;   ///< empty: no pick log
  GraspFeedback* feedback = nullptr;     ///< null: NoGraspFeedback
  SessionRecorder* recorder = nullptr;   ///< null: no recording
  /// Called on every state transition and after every attempt (status line, tests).
  std::function<void(const CellTransition&)> on_transition;
  std::function<void(const RunSummary&)> on_pick;
  double recover_timeout_s = 10.0;       ///< longest wait for a link/protective stop to clear
  /// The first grasp and retries of a fruit seen again where it was (fruit_tracker.hpp).
  int max_attempts_per_fruit = kDefaultMaxAttemptsPerFruit;
};

class PickingCell {
 public:
  PickingCell(const CellConfig& config, Arm& arm, Valve& valve, Camera& camera, const PoseHistory& history,
              PickingCellOptions options = {});
  ~PickingCell();
  PickingCell(const PickingCell&) = delete;
  PickingCell& operator=(const PickingCell&) = delete;

  /// Runs the loop until the limits, a stop request or a fault. Returns the summary
  /// (exceptions from the roles are handled inside and end in FAULT/STOPPED, except
  /// calibration/config errors during INIT, which propagate).
  RunSummary run(const RunLimits& limits = {});
  /// Thread- and signal-safe: asks the loop to stop (arm stopped, valve safe, logs flushed).
  void request_stop() noexcept { stop_requested_.store(true); }
  bool stop_requested() const noexcept { return stop_requested_.load(); }

  const CellStateMachine& state_machine() const noexcept { return sm_; }
  const FramePipeline& pipeline() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  CellStateMachine sm_;
  std::atomic<bool> stop_requested_{false};
};

}  // namespace softpick
