#pragma once
// The simulated UR controller behind `softpick-sim` and the tests. It serves the
// robot's real interfaces on loopback — RTDE (30004), Modbus TCP (5020 by
// default, 502 on a robot) and the secondary interface that takes the robot
// program (30002) — and moves a simulated UR5e with trapezoidal profiles under
// the commanded limits. It cannot interpret URScript: it checks the contract
// version the uploaded script declares and then runs that contract natively,
// reading the command registers of the link the script was rendered for.
//
// It also serves the Dashboard server (29999 on a robot) over a SimRobotSafety,
// the one model of the robot mode and the safety status: RTDE robot_mode /
// safety_mode / safety_status and the Modbus UR state report it, and the arm
// halts (motion dropped, a moving command ends in ERR_PROTECTIVE_STOP) whenever
// it does not allow motion or the robot is not RUNNING.
//
// The controller steps at 500 Hz on its own thread. Observers (the simulated
// cell: camera, gripper, belt) read the arm through flange_pose_at() and the
// step callback, never through the network.
#include <Eigen/Geometry>
#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "softpick/arm/rtde/protocol.hpp"
#include "softpick/arm/script_uploader.hpp"
#include "softpick/core/pose.hpp"
#include "softpick/sim/dashboard_server.hpp"
#include "softpick/sim/ur_kinematics.hpp"

namespace softpick::sim {

struct SimControllerOptions {
  std::string bind_host = "127.0.0.1";  ///< loopback by default: never listens on a network
  int rtde_port = 0;                    ///< 0 = ephemeral (tests); softpick-sim uses 30004
  int modbus_port = 0;                  ///< 0 = ephemeral; softpick-sim uses 5020
  int script_port = 0;                  ///< 0 = ephemeral; softpick-sim uses 30002
  int dashboard_port = 0;               ///< 0 = ephemeral; softpick-sim uses 29999
  arm::rtde::ControllerVersion controller_version{5, 15, 0, 0};
  double cycle_hz = 500.0;              ///< e-Series control loop
  UrPose initial_flange_pose{0.0, -0.40, 0.45, M_PI, 0.0, 0.0};
  /// The program is already running (as if installed on the pendant), speaking
  /// this link; otherwise it starts when a script arrives on the script port.
  bool program_preinstalled = false;
  std::string preinstalled_link = "rtde";
  int preinstalled_watchdog_ms = 250;
  ScriptValve preinstalled_valve;
  /// Robot-side speed ceilings (the robot's own safety limits).
  double max_linear_speed_m_s = 1.0;
  double max_linear_accel_m_s2 = 5.0;
  double max_joint_speed_rad_s = 3.14;
  double max_joint_accel_rad_s2 = 10.0;
  /// The controller's clock against the PC's: it starts at clock_offset_s and
  /// runs clock_drift_ppm fast (a real controller's crystal is not the PC's).
  /// Everything the simulation stamps (RTDE timestamp, history) uses it.
  double clock_offset_s = 0.0;
  double clock_drift_ppm = 0.0;
};

/// A snapshot of the simulated arm.
struct SimArmSnapshot {
  double robot_time_s = 0;
  Eigen::Isometry3d flange = Eigen::Isometry3d::Identity();
  JointVector q_rad{};
  Eigen::Vector3d linear_velocity_m_s = Eigen::Vector3d::Zero();
  bool moving = false;
  /// The robot time of the last control step that ended with every joint still
  /// (a brake that hands over to the next motion rests for one step: a sampler
  /// of `moving` can miss it, this cannot).
  double last_at_rest_robot_time_s = 0;
  /// The arm is halted by the safety model: a protective stop or any other stop,
  /// or the robot not RUNNING (SimController::safety()).
  bool protective_stop = false;
  bool program_running = false;
  int program_state = 0;
  int ack_sequence = 0;
  int watchdog_trips = 0;
  /// The robot's digital outputs, as RTDE's actual_digital_output_bits: bits
  /// 0–7 standard, 16–17 tool. The program drives them (a robot_output valve).
  std::uint32_t digital_output_bits = 0;
  int valve_state = 2;  ///< regs::ValveOutput as the program reports it
  /// While servo_linear runs: the target it tracked in this cycle (the pose
  /// registers as read by the program), base → flange.
  std::optional<Eigen::Isometry3d> servo_target;
};

class SimController {
 public:
  /// Binds every service and starts the control thread. Throws LinkError when a
  /// port cannot be bound, GeometryError when the initial pose is unreachable.
  explicit SimController(SimControllerOptions options = {});
  ~SimController();
  SimController(const SimController&) = delete;
  SimController& operator=(const SimController&) = delete;

  int rtde_port() const;
  int modbus_port() const;
  int script_port() const;
  int dashboard_port() const;
  const std::string& host() const;
  /// The robot and safety state the Dashboard server serves (starts RUNNING,
  /// NORMAL, in remote control). Tests press its e-stop, switch it to local
  /// control, …; the arm follows it within one control step.
  SimRobotSafety& safety();

  SimArmSnapshot snapshot() const;
  /// The flange pose at robot time t_s, interpolated from the recent history
  /// (the last few seconds); clamps outside it.
  Eigen::Isometry3d flange_pose_at(double robot_time_s) const;
  double robot_time_s() const;
  /// The controller's clock at a PC steady-clock instant, exactly (for tests of
  /// the PC-side clock estimate): the newest control step's nominal instant and
  /// time, carried on at the clock's rate.
  double true_robot_time_at(std::chrono::steady_clock::time_point at) const;

  /// Called on the control thread after every step, with the new snapshot. Keep it short.
  void set_step_callback(std::function<void(const SimArmSnapshot&)> callback);

  // ---- fault injection -------------------------------------------------------------
  /// safety().trigger_protective_stop(), and the arm halts at once.
  void trigger_protective_stop();
  /// The operator clears the protective stop on the pendant: NORMAL again at once
  /// (no 5 s rule; an e-stop or another operator-only stop is left as it is).
  void clear_protective_stop();
  /// Closes every RTDE and Modbus connection (listeners stay: clients may reconnect).
  void drop_connections();
  /// Sends nothing on RTDE and answers nothing on Modbus for duration_s.
  void stall_for(double duration_s);
  /// Modbus write requests land one word at a time, gap_between_words apart
  /// (UrModbusServer::set_word_by_word_writes); nullopt lands them whole.
  void tear_modbus_writes(std::optional<std::chrono::microseconds> gap_between_words);
  /// The next RTDE recipe setup is refused (NOT_FOUND for every variable).
  void refuse_next_recipe();
  /// Stops the robot program (as pressing stop on the pendant).
  void stop_program();

  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace softpick::sim
