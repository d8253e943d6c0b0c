#pragma once
// The simulated cell: the simulated UR controller, the world around it (belt
// and fruit), the soft gripper and the ground-truth score, tied together on the
// robot clock.
//
// CellModel is the deterministic core: given the arm's state at successive robot
// times and valve commands stamped on the robot clock, it advances the world,
// steps the gripper and records every fruit's fate. SimCell runs a CellModel
// from the SimController's 500 Hz step callback and hands the controller code
// only a Camera, a Valve and the arm link — never the World.
//
// Held fruit: a captured fruit leaves the World (removed with reason "grasped",
// so the camera no longer renders it) and lives in the gripper until released.
// A released fruit (picked, damaged or dropped) does not come back. A knocked
// fruit is shoved away from the gripper axis by 2–5 cm (horizontally, its
// direction jittered; seeded by the run seed and the fruit id, so deterministic)
// and stays on the belt between the rails. Fruit seen = fruit spawned (the highest fruit id).
//
// The gripper's tool length (SoftGripperParams::tool_length_m, 0.12 m by
// default) is the TCP offset the controller's plan must use.
#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "softpick/camera/camera.hpp"
#include "softpick/camera/stereo_camera.hpp"
#include "softpick/gripper/valve.hpp"
#include "softpick/sim/scene.hpp"
#include "softpick/sim/score.hpp"
#include "softpick/sim/sim_controller.hpp"
#include "softpick/sim/soft_gripper.hpp"
#include "softpick/sim/stereo_rig.hpp"
#include "softpick/sim/world.hpp"

namespace softpick::sim {

/// The bin footprint of a scene: the opening around bin.centre_m, above the belt plane.
BinRegion bin_region(const Scene& scene);

class CellModel {
 public:
  /// Throws InputError (bad gripper parameters, a static table that cannot fit its fruit).
  CellModel(Scene scene, std::uint32_t seed, SoftGripperParams gripper = {});
  CellModel(const CellModel&) = delete;
  CellModel& operator=(const CellModel&) = delete;

  /// The valve changed at robot time t_s (true = inflate).
  void valve_command(bool inflate, double robot_time_s);
  /// Advances to robot time t_s (non-decreasing) with the true flange pose and
  /// velocity there: the world moves, the gripper steps, fates are recorded.
  void step(double robot_time_s, const Eigen::Isometry3d& flange, const Eigen::Vector3d& flange_velocity_m_s);

  const World& world() const noexcept { return world_; }
  /// For scripted scenarios and tests (placing fruit). Not for the controller.
  World& world() noexcept { return world_; }
  const SoftGripper& gripper() const noexcept { return gripper_; }
  const BinRegion& bin() const noexcept { return bin_; }
  /// The score so far, with fruit_seen and duration up to the last step.
  Score score() const;
  double time_s() const noexcept { return world_.time_s(); }

 private:
  struct GraspInfo {
    double time_s = 0;
    Eigen::Vector3d fruit_centre_m;
    Eigen::Vector3d grasp_point_m;
    std::string type;
  };
  void on_removed(const RemovedFruit& r);
  /// A knocked fruit: shoved away from the gripper axis (see the file comment).
  void push_aside(std::uint64_t fruit_id, const Eigen::Vector3d& grasp_point_m);

  World world_;
  SoftGripper gripper_;
  BinRegion bin_;
  Score score_;
  std::uint64_t max_id_seen_ = 0;
  std::optional<GraspInfo> held_grasp_;
  std::vector<GraspCandidate> candidates_;  // reused every step
  std::uint32_t seed_;
};

struct SimCellOptions {
  SimControllerOptions controller;
  SoftGripperParams gripper;
  std::optional<std::uint32_t> seed;  ///< default: the scene's seed
  double camera_max_fps = 30.0;
  /// Delivery latency of the cell's cameras [s], [0, 10]: the frame rendered at
  /// robot time t arrives (and is stamped) at t + camera_latency_s (SimCameraOptions).
  double camera_latency_s = 0.0;
  /// The robot digital output the gripper's valve hangs on, for robot_output
  /// valves (the robot program drives it); the valves of make_valve() drive the
  /// gripper too. Only `output` and `pin` matter here.
  ScriptValve valve_output{ScriptValveOutput::tool, 0, true};
};

class SimCell {
 public:
  /// Starts the controller (binds its ports) and the world at robot time 0.
  /// Throws LinkError (a port), InputError (scene or gripper parameters).
  SimCell(Scene scene, SimCellOptions options = {});
  ~SimCell();
  SimCell(const SimCell&) = delete;
  SimCell& operator=(const SimCell&) = delete;

  SimController& controller() noexcept { return *controller_; }
  /// The eye-in-hand camera. It may outlive the cell: grab() then throws HardwareError.
  std::unique_ptr<Camera> make_camera();
  /// A valve (unconfigured) whose writes drive the gripper, stamped on the robot
  /// clock. It may outlive the cell: its writes then no longer reach a gripper.
  std::unique_ptr<Valve> make_valve(ValveSafeState safe_state = ValveSafeState::vent);
  /// The stereo pair on the gripper (stereo_rig.hpp), for the deformation monitor:
  /// each pair shows the fruit the fingers hold or close on (the nearest within
  /// 5 cm of the grasp point) where it truly is relative to the gripper, squeezed
  /// by FruitSqueezeModel at the gripper's pressure, at most max_fps pairs per
  /// second. It may outlive the cell: grab() then throws HardwareError.
  std::unique_ptr<StereoCamera> make_stereo_camera(StereoRigSpec spec = StereoRigSpec::on_cell(), double max_fps = 30);

  /// The score so far (thread-safe).
  Score score() const;
  /// Pressure in the gripper at the latest step [kPa] (thread-safe).
  double gripper_pressure_kpa() const;
  std::uint32_t seed() const noexcept { return seed_; }
  const Scene& scene() const noexcept { return scene_; }

  /// Stops the controller; the model no longer advances.
  void stop();

 private:
  struct Shared;
  Scene scene_;
  std::uint32_t seed_;
  double camera_max_fps_;
  double camera_latency_s_;
  std::shared_ptr<Shared> shared_;  // shared with cameras and valves, which may outlive the cell
  std::unique_ptr<SimController> controller_;
};

}  // namespace softpick::sim
