#pragma once
// The composition root: the one place the cell's hardware roles are built from
// the config — the arm (over RTDE or Modbus), the valve, the camera, the pose
// history fed from the arm's state stream and, with `arm.link: sim`, the
// in-process simulated cell (SimCell: controller, world, gripper, camera) they
// talk to, the arm over loopback sockets through the same client code a real
// UR arm gets.
//
// This part (bringup) sits above both the controller (cell) and the simulator
// (sim); the cell links neither it nor the simulator (checked at configure time,
// cmake/PartGraph.cmake). Programs build a CellHardware and hand its roles to
// PickingCell as interfaces; the simulated world stays behind simulator(), which
// only the ground-truth score and fault injection read.
//
// A new hardware implementation (a camera, a valve, an arm link) is chosen here,
// by the kind its config section names.
#include <memory>
#include <optional>
#include <string>

#include "softpick/arm/arm.hpp"
#include "softpick/arm/dashboard_client.hpp"
#include "softpick/arm/pose_history.hpp"
#include "softpick/arm/script_uploader.hpp"
#include "softpick/camera/camera.hpp"
#include "softpick/camera/stereo_camera.hpp"
#include "softpick/cell/grasp_feedback.hpp"
#include "softpick/config/cell_config.hpp"
#include "softpick/gripper/valve.hpp"

namespace softpick {
namespace sim {
class SimCell;
}

/// Command-line overrides of the config's link settings.
struct LinkOverrides {
  std::optional<ArmLink> link;      ///< rtde or modbus (sim: the in-process sim over RTDE)
  std::optional<std::string> host;  ///< connect to this host instead (e.g. a running softpick-sim)
  std::optional<int> port;          ///< the RTDE or Modbus port, whichever the link uses
  bool with_camera = true;          ///< false: arm and valve only (camera() must not be called)
};

/// The robot output the program drives the gripper valve on: none unless
/// valve.kind is robot_output.
ScriptValve robot_output_wiring(const ValveConfig& valve);

class CellHardware {
 public:
  /// Builds (but does not connect) the roles. Throws InputError / HardwareError / LinkError.
  static std::unique_ptr<CellHardware> create(const CellConfig& config, const LinkOverrides& overrides = {});
  ~CellHardware();

  Arm& arm() noexcept { return *arm_; }
  Valve& valve() noexcept { return *valve_; }
  Camera& camera() noexcept { return *camera_; }
  /// The controller's Dashboard server (arm.host, arm.dashboard_port; the
  /// in-process sim's own port when it built the sim), for recovering from a
  /// stop. Built, never connected here: its user connects when it needs it.
  /// Always present; one thread at a time.
  arm::DashboardClient* dashboard() noexcept { return dashboard_.get(); }
  /// The arm's recent poses (fed from its state stream from creation on), for
  /// pairing frames with the pose at their capture instant.
  const PoseHistory& pose_history() const noexcept { return *history_; }
  /// The grasp's feedback stage: the stereo deformation monitor when the config's
  /// monitor: section enables it (its stereo pair from the simulated cell, two
  /// cameras or two folders), else nullptr (PickingCell then uses none).
  GraspFeedback* feedback() noexcept { return feedback_.get(); }
  /// The in-process simulated cell, or nullptr on a real cell or an external sim.
  /// For the ground-truth score and fault injection only — never for control.
  sim::SimCell* simulator() noexcept { return sim_.get(); }

 private:
  CellHardware() = default;
  // Declaration order is destruction order reversed: the recorder, camera,
  // valve and arm go before the simulated cell they talk to, and the valve
  // before the arm (a robot_output valve vents through it).
  std::unique_ptr<sim::SimCell> sim_;
  std::unique_ptr<Arm> arm_;
  std::unique_ptr<arm::DashboardClient> dashboard_;
  std::unique_ptr<Valve> valve_;
  std::unique_ptr<PoseHistory> history_;
  std::unique_ptr<Camera> camera_;
  std::unique_ptr<StereoCamera> stereo_;
  std::unique_ptr<GraspFeedback> feedback_;  // uses stereo_: destroyed first
  std::unique_ptr<PoseHistoryRecorder> recorder_;
};

}  // namespace softpick
