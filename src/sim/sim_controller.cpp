#include "softpick/sim/sim_controller.hpp"

#include <algorithm>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>

#include "softpick/net/socket.hpp"
#include "softpick/arm/modbus/modbus_client.hpp"
#include "softpick/arm/register_map.hpp"
#include "softpick/arm/rtde/variables.hpp"
#include "softpick/arm/script_uploader.hpp"
#include "softpick/core/errors.hpp"
#include "softpick/sim/modbus_server.hpp"
#include "softpick/sim/motion.hpp"
#include "softpick/sim/rtde_server.hpp"
#include "softpick/sim/servo_step.hpp"

namespace softpick::sim {
namespace {

using arm::rtde::RtdeType;
using arm::rtde::RtdeValue;

constexpr int kRegisters = 48;
constexpr int kRuntimeStopped = 1;
constexpr int kRuntimePlaying = 2;
constexpr double kPreemptStopAccelMS2 = 3.0;  // PREEMPT_STOP_ACCEL_M_S2 of the script
constexpr double kServoExitAccelRadS2 = 4.0;  // SERVO_EXIT_ACCEL_RAD_S2 of the script

RtdeValue number_as(RtdeType type, double v) {
  switch (type) {
    case RtdeType::boolean: return v != 0;
    case RtdeType::uint8: return static_cast<std::uint8_t>(v);
    case RtdeType::uint32: return static_cast<std::uint32_t>(v);
    case RtdeType::uint64: return static_cast<std::uint64_t>(v);
    case RtdeType::int32: return static_cast<std::int32_t>(v);
    case RtdeType::float64: return v;
    default: return arm::rtde::zero_value(type);
  }
}

double number_of(const RtdeValue& value) {
  return std::visit(
      [](const auto& x) -> double {
        using X = std::decay_t<decltype(x)>;
        if constexpr (std::is_arithmetic_v<X>) return static_cast<double>(x);
        else return 0.0;
      },
      value);
}

/// "prefix_N" → N when `name` starts with prefix_ and N is a register number.
int register_index(std::string_view name, std::string_view prefix) {
  if (name.substr(0, prefix.size()) != prefix) return -1;
  int n = 0;
  const auto digits = name.substr(prefix.size());
  if (digits.empty()) return -1;
  for (char c : digits) {
    if (c < '0' || c > '9') return -1;
    n = n * 10 + (c - '0');
  }
  return n < kRegisters ? n : -1;
}

arm::rtde::Vector6d to_vec6(const UrPose& p) { return {p[0], p[1], p[2], p[3], p[4], p[5]}; }

/// UR's number for a robot mode (RTDE robot_mode, Modbus register 258): NO_CONTROLLER −1,
/// DISCONNECTED 0, CONFIRM_SAFETY 1, BOOTING 2, POWER_OFF 3, POWER_ON 4, IDLE 5, BACKDRIVE 6,
/// RUNNING 7, UPDATING_FIRMWARE 8.
int ur_robot_mode(arm::RobotMode m) {
  using arm::RobotMode;
  switch (m) {
    case RobotMode::no_controller: return -1;
    case RobotMode::disconnected: return 0;
    case RobotMode::confirm_safety: return 1;
    case RobotMode::booting: return 2;
    case RobotMode::power_off: return 3;
    case RobotMode::power_on: return 4;
    case RobotMode::idle: return 5;
    case RobotMode::backdrive: return 6;
    case RobotMode::running: return 7;
    case RobotMode::updating_firmware: return 8;
  }
  return -1;
}

/// UR's number for a safety status (RTDE safety_mode / safety_status, Modbus register 266):
/// NORMAL 1, REDUCED 2, PROTECTIVE_STOP 3, RECOVERY 4, SAFEGUARD_STOP 5, SYSTEM_EMERGENCY_STOP 6,
/// ROBOT_EMERGENCY_STOP 7, VIOLATION 8, FAULT 9, VALIDATE_JOINT_ID 10, UNDEFINED_SAFETY_MODE 11,
/// AUTOMATIC_MODE_SAFEGUARD_STOP 12, SYSTEM_THREE_POSITION_ENABLING_STOP 13 (12, 13: e-Series).
int ur_safety_mode(arm::SafetyStatus s) {
  using arm::SafetyStatus;
  switch (s) {
    case SafetyStatus::normal: return 1;
    case SafetyStatus::reduced: return 2;
    case SafetyStatus::protective_stop: return 3;
    case SafetyStatus::recovery: return 4;
    case SafetyStatus::safeguard_stop: return 5;
    case SafetyStatus::system_emergency_stop: return 6;
    case SafetyStatus::robot_emergency_stop: return 7;
    case SafetyStatus::violation: return 8;
    case SafetyStatus::fault: return 9;
    case SafetyStatus::validate_joint_id: return 10;
    case SafetyStatus::undefined_safety_mode: return 11;
    case SafetyStatus::automatic_mode_safeguard_stop: return 12;
    case SafetyStatus::system_three_position_enabling_stop: return 13;
  }
  return 11;
}

/// The safety model lets the arm move: nothing stops it and it is RUNNING.
bool motion_allowed(const SimRobotSafety& safety) {
  return arm::allows_motion(safety.safety_status()) && safety.robot_mode() == arm::RobotMode::running;
}

}  // namespace

struct SimController::Impl final : RtdeDataSource {
  SimControllerOptions options;
  UrKinematics kinematics{UrKinematicsParams::ur5e()};

  mutable std::mutex mutex;
  // Arm
  double t_s = 0;
  double clock_rate = 1.0;  // controller seconds per PC second
  std::chrono::steady_clock::time_point step_nominal{};  // the newest step's scheduled PC instant
  std::atomic<std::chrono::steady_clock::rep> last_cycle_ns{0};  // the same, readable without the lock
  JointVector q{};
  JointVector qd{};
  Eigen::Isometry3d flange = Eigen::Isometry3d::Identity();
  Eigen::Vector3d v_lin = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_ang = Eigen::Vector3d::Zero();
  std::unique_ptr<Motion> motion;
  double motion_start_s = 0;
  // servo_linear in progress (then `motion` is empty): it has no planned end, so
  // it is stepped rather than sampled, toward servo_target re-read every cycle.
  std::optional<LinearServo> servo;
  UrPose servo_target{};
  // The robot and safety state (the Dashboard server's, the single source of
  // truth): halted while it does not allow motion or the arm is not RUNNING,
  // re-read at every control step. Locked after `mutex` when both are held.
  SimRobotSafety safety;
  bool halted = false;
  double last_at_rest_s = 0;  // the last step that ended with every joint still
  std::deque<std::pair<double, Eigen::Isometry3d>> history;
  // Registers (RTDE external-client range and below)
  std::array<std::int32_t, kRegisters> in_int{};
  std::array<double, kRegisters> in_double{};
  std::array<std::int32_t, kRegisters> out_int{};
  std::array<double, kRegisters> out_double{};
  // Program (the contract, run natively)
  bool program_running = false;
  ScriptLink program_link = ScriptLink::rtde;
  int program_contract = 0;
  int script_watchdog_ms = 250;
  std::int32_t last_sequence = 0;
  std::int32_t last_heartbeat = 0;
  double last_heartbeat_change_s = 0;
  regs::ProgramState program_state = regs::ProgramState::idle;
  regs::ProgramError program_error = regs::ProgramError::none;
  std::int32_t ack_sequence = 0;
  int watchdog_trips = 0;
  bool watchdog_tripped = false;  // the heartbeat is stale now (the script's watchdog_tripped)
  ScriptValve valve_wiring;        // from the script header: which output drives the gripper valve
  regs::ValveOutput valve_state = regs::ValveOutput::not_wired;
  std::uint32_t digital_output_bits = 0;  // bits 0–7 standard, 16–17 tool (actual_digital_output_bits)

  std::function<void(const SimArmSnapshot&)> step_callback;

  std::unique_ptr<RtdeServer> rtde;
  std::unique_ptr<UrModbusServer> modbus;
  std::unique_ptr<DashboardServer> dashboard;  // serves `safety`, declared after it
  net::TcpListener script_listener;
  std::atomic<bool> quit{false};
  std::thread control_thread;
  std::thread script_thread;

  // ---- RtdeDataSource (called by the RTDE server's threads) ---------------------
  std::optional<std::chrono::steady_clock::time_point> last_cycle() const override {
    const auto ns = last_cycle_ns.load();
    if (ns == 0) return std::nullopt;
    return std::chrono::steady_clock::time_point(std::chrono::steady_clock::duration(ns));
  }

  RtdeValue read(std::string_view name) override {
    std::lock_guard lock(mutex);
    const auto type = arm::rtde::output_type(name);
    const RtdeType t = type.value_or(RtdeType::float64);
    if (name == "timestamp") return t_s;
    if (name == "actual_TCP_pose" || name == "target_TCP_pose") return to_vec6(ur_pose_from_isometry(flange));
    if (name == "actual_q" || name == "target_q") return arm::rtde::Vector6d(q);
    if (name == "actual_qd" || name == "target_qd") return arm::rtde::Vector6d(qd);
    if (name == "actual_TCP_speed" || name == "target_TCP_speed")
      return arm::rtde::Vector6d{v_lin.x(), v_lin.y(), v_lin.z(), v_ang.x(), v_ang.y(), v_ang.z()};
    if (name == "robot_mode") return number_as(t, ur_robot_mode(safety.robot_mode()));
    if (name == "safety_mode" || name == "safety_status") return number_as(t, ur_safety_mode(safety.safety_status()));
    if (name == "runtime_state") return number_as(t, program_running ? kRuntimePlaying : kRuntimeStopped);
    if (name == "speed_scaling" || name == "target_speed_fraction") return number_as(t, 1.0);
    if (name == "actual_digital_output_bits") return number_as(t, digital_output_bits);
    if (int n = register_index(name, "output_int_register_"); n >= 0) return number_as(t, out_int[n]);
    if (int n = register_index(name, "output_double_register_"); n >= 0) return number_as(t, out_double[n]);
    if (int n = register_index(name, "input_int_register_"); n >= 0) return number_as(t, in_int[n]);
    if (int n = register_index(name, "input_double_register_"); n >= 0) return number_as(t, in_double[n]);
    return arm::rtde::zero_value(t);
  }

  void write(std::string_view name, const RtdeValue& value) override {
    std::lock_guard lock(mutex);
    if (int n = register_index(name, "input_int_register_"); n >= 0) in_int[n] = static_cast<std::int32_t>(number_of(value));
    else if (int m = register_index(name, "input_double_register_"); m >= 0) in_double[m] = number_of(value);
  }

  // ---- the program ----------------------------------------------------------------
  struct CommandInputs {
    regs::CommandCode code = regs::CommandCode::none;
    std::int32_t sequence = 0, heartbeat = 0, watchdog_ms = 0, valve = 0;
    UrPose target{};
    double speed = 0, acceleration = 0;
    /// The block came from one write. Over Modbus, as the script's seqlock: the
    /// generation even before the block was read and unchanged after it.
    bool whole = true;
  };
  // A command acknowledged while the previous motion brakes to rest; it starts then.
  std::optional<CommandInputs> preempting;

  CommandInputs read_commands() const {
    CommandInputs c;
    if (program_link == ScriptLink::rtde) {
      c.code = static_cast<regs::CommandCode>(in_int[regs::kInCommandCode]);
      c.sequence = in_int[regs::kInSequence];
      c.heartbeat = in_int[regs::kInHeartbeat];
      c.watchdog_ms = in_int[regs::kInWatchdogTimeoutMs];
      c.valve = in_int[regs::kInValve];
      for (int i = 0; i < 6; ++i) c.target[static_cast<std::size_t>(i)] = in_double[regs::kInPoseFirst + i];
      c.speed = in_double[regs::kInSpeed];
      c.acceleration = in_double[regs::kInAcceleration];
      return c;
    }
    // Three reads, as the script's: the generation, the block, the generation.
    const std::uint16_t generation = modbus->read_general_purpose(regs::kMbGeneration);
    const int first = regs::kMbCommandCode;
    const auto r = modbus->read_general_purpose(first, regs::kMbValve - first + 1);
    c.whole = generation % 2 == 0 && modbus->read_general_purpose(regs::kMbGeneration) == generation;
    auto at = [&](int reg) { return r[static_cast<std::size_t>(reg - first)]; };
    c.code = static_cast<regs::CommandCode>(at(regs::kMbCommandCode));
    c.sequence = at(regs::kMbSequence);
    c.heartbeat = at(regs::kMbHeartbeat);
    c.watchdog_ms = at(regs::kMbWatchdogTimeoutMs);
    c.valve = at(regs::kMbValve);
    std::array<std::uint16_t, 12> pose{};
    for (int i = 0; i < 12; ++i) pose[static_cast<std::size_t>(i)] = at(regs::kMbPoseFirst + i);
    c.target = modbus::pose_from_command_registers(pose);
    c.speed = modbus::value_from_micro(modbus::int32_from_registers(at(regs::kMbSpeed), at(regs::kMbSpeed + 1)));
    c.acceleration =
        modbus::value_from_micro(modbus::int32_from_registers(at(regs::kMbAcceleration), at(regs::kMbAcceleration + 1)));
    return c;
  }

  void fail_command(std::int32_t seq, regs::ProgramError e) {
    // Any new sequence ends a servo; the script's reject() stops the arm first.
    if (servo) brake(kPreemptStopAccelMS2);
    ack_sequence = seq;
    program_state = regs::ProgramState::error;
    program_error = e;
  }

  void start_motion(std::unique_ptr<Motion> m, std::int32_t seq) {
    servo.reset();
    motion = std::move(m);
    motion_start_s = t_s;
    ack_sequence = seq;
    program_state = regs::ProgramState::moving;
    program_error = regs::ProgramError::none;
  }

  void brake(double accel_m_s2) {
    preempting.reset();  // a stop (or a fault) wins over a command waiting for the arm to stop
    if (!motion && !servo) return;
    servo.reset();
    try {
      motion = std::make_unique<LinearStop>(kinematics, q, v_lin, v_ang, accel_m_s2);
      motion_start_s = t_s;
    } catch (const Error& e) {
      spdlog::warn("sim: stopl path not reachable ({}); stopping at once", e.what());
      motion.reset();
    }
  }

  void execute(const CommandInputs& c) {
    using regs::CommandCode;
    if (c.code == CommandCode::none) return;
    if (halted) return fail_command(c.sequence, regs::ProgramError::protective_stop);
    const bool linear = c.code == CommandCode::move_linear || c.code == CommandCode::stop;
    const double vmax = linear ? options.max_linear_speed_m_s : options.max_joint_speed_rad_s;
    const double amax = linear ? options.max_linear_accel_m_s2 : options.max_joint_accel_rad_s2;
    if (c.code == CommandCode::stop) {
      if (!(c.acceleration > 0 && c.acceleration <= amax)) return fail_command(c.sequence, regs::ProgramError::bad_command);
      ack_sequence = c.sequence;
      program_error = regs::ProgramError::none;
      if (motion || servo) {
        brake(c.acceleration);
        program_state = regs::ProgramState::moving;
      } else {
        program_state = regs::ProgramState::done;
      }
      return;
    }
    // A command that replaces a running motion waits for the arm to come to
    // rest first, as the script's motion thread does (stopl before the new move):
    // jumping from one velocity to another would be an impossible acceleration
    // (and would shake a held fruit out of the fingers).
    if ((motion || servo) && (v_lin.norm() > 1e-6 || v_ang.norm() > 1e-6)) {
      brake(kPreemptStopAccelMS2);
      preempting = c;
      ack_sequence = c.sequence;
      program_state = regs::ProgramState::moving;
      program_error = regs::ProgramError::none;
      return;
    }
    if (c.code == CommandCode::servo_linear) return start_servo(c);
    if (!is_finite(c.target) || !(c.speed > 0 && c.speed <= vmax) || !(c.acceleration > 0 && c.acceleration <= amax))
      return fail_command(c.sequence, regs::ProgramError::bad_command);
    const Eigen::Isometry3d to = isometry_from_ur_pose(c.target);
    try {
      if (c.code == CommandCode::move_linear) {
        CartesianLimits limits;
        limits.speed_m_s = c.speed;
        limits.accel_m_s2 = c.acceleration;
        start_motion(std::make_unique<LinearMove>(kinematics, q, to, limits), c.sequence);
      } else if (c.code == CommandCode::move_joint) {
        const JointVector q_to = kinematics.closest_ik(to, q);
        start_motion(std::make_unique<JointMove>(kinematics, q, q_to, JointLimits::uniform(c.speed, c.acceleration)),
                     c.sequence);
      } else {
        fail_command(c.sequence, regs::ProgramError::bad_command);
      }
    } catch (const GeometryError& e) {
      spdlog::debug("sim: command {} unreachable: {}", c.sequence, e.what());
      fail_command(c.sequence, regs::ProgramError::unreachable);
    }
  }

  // As the script's validate() for CMD_SERVO_LINEAR: linear speed in range (the
  // acceleration is unused), a finite target reachable from the current joints.
  void start_servo(const CommandInputs& c) {
    if (!is_finite(c.target) || !(c.speed > 0 && c.speed <= options.max_linear_speed_m_s))
      return fail_command(c.sequence, regs::ProgramError::bad_command);
    const IkResult ik = kinematics.try_closest_ik(isometry_from_ur_pose(c.target), q);
    if (!ik) {
      spdlog::debug("sim: servo command {} unreachable: {}", c.sequence, ik.reason);
      return fail_command(c.sequence, regs::ProgramError::unreachable);
    }
    // A running motion is replaced at once, as the other commands here do.
    motion.reset();
    // servoj's smoothing: twice the robot's linear acceleration ceiling.
    servo.emplace(kinematics, q, c.speed, kServoMaxRotSpeedRadS, options.max_joint_speed_rad_s,
                  2 * options.max_linear_accel_m_s2);
    servo_target = c.target;
    ack_sequence = c.sequence;
    program_state = regs::ProgramState::moving;
    program_error = regs::ProgramError::none;
  }

  /// One cycle of servo_track(): toward the latest target; an unreachable or
  /// non-finite one ends the servo with ERR_UNREACHABLE and a stopj.
  void step_servo(double dt_s) {
    try {
      const MotionSample& s = servo->step(isometry_from_ur_pose(servo_target), dt_s);
      flange = s.pose;
      q = *s.q_rad;
      qd = *s.qd_rad_s;
      v_lin = s.linear_velocity_m_s;
      v_ang = s.angular_velocity_rad_s;
    } catch (const GeometryError& e) {
      spdlog::debug("sim: servo ended: {}", e.what());
      servo.reset();
      program_state = regs::ProgramState::error;
      program_error = regs::ProgramError::unreachable;
      motion = std::make_unique<JointStop>(kinematics, q, qd, kServoExitAccelRadS2);
      motion_start_s = t_s;
    }
  }

  // ---- the valve on a robot output (the script's drive_valve_output & co.) ----------
  void drive_valve_output(bool energise) {
    if (valve_wiring.output == ScriptValveOutput::none) return;
    const int bit = (valve_wiring.output == ScriptValveOutput::tool ? 16 : 0) + valve_wiring.pin;
    if (energise) digital_output_bits |= (1u << bit);
    else digital_output_bits &= ~(1u << bit);
  }

  // follow_valve_register(): a latched (watchdog-vented) output follows the
  // register again only after the PC has written vent, with the heartbeat alive.
  void follow_valve_register(std::int32_t wanted_register) {
    if (valve_wiring.output == ScriptValveOutput::none) return;
    const auto wanted = wanted_register == static_cast<std::int32_t>(regs::ValveOutput::energised)
                            ? regs::ValveOutput::energised
                            : regs::ValveOutput::vented;
    if (valve_state == regs::ValveOutput::watchdog_vented) {
      if (wanted == regs::ValveOutput::vented && !watchdog_tripped) valve_state = regs::ValveOutput::vented;
    } else if (wanted != valve_state) {
      drive_valve_output(wanted == regs::ValveOutput::energised);
      valve_state = wanted;
    }
  }

  void run_program() {
    if (!program_running) return;
    const CommandInputs c = read_commands();
    // As watchdog_limit_s() of the script: the register may only shorten the uploaded timeout.
    const int effective_ms = c.watchdog_ms > 0 ? std::min(c.watchdog_ms, script_watchdog_ms) : script_watchdog_ms;
    const double watchdog_s = effective_ms * 1e-3;
    if (c.heartbeat != last_heartbeat) {
      last_heartbeat = c.heartbeat;
      last_heartbeat_change_s = t_s;
      watchdog_tripped = false;
    } else if (t_s - last_heartbeat_change_s > watchdog_s && !watchdog_tripped) {
      // The PC stopped kicking the watchdog: stop the arm (and vent the valve)
      // and wait for a new command.
      watchdog_tripped = true;
      if (motion || servo) brake(options.max_linear_accel_m_s2);
      if (valve_wiring.output != ScriptValveOutput::none && valve_wiring.vent_on_watchdog) {
        drive_valve_output(false);
        valve_state = regs::ValveOutput::watchdog_vented;
      }
      program_state = regs::ProgramState::watchdog;
      ++watchdog_trips;
      spdlog::warn("sim: heartbeat unchanged for {:.0f} ms (watchdog {:.0f} ms): arm stopped{}",
                   (t_s - last_heartbeat_change_s) * 1e3, watchdog_s * 1e3,
                   valve_state == regs::ValveOutput::watchdog_vented ? ", valve vented" : "");
    }
    if (program_contract != regs::kContractVersion) return;  // cannot run another contract
    follow_valve_register(c.valve);
    // A torn block (a write under way) is read again next cycle; the
    // heartbeat and the valve are one word each and cannot tear.
    if (!c.whole) return;
    // servo_linear tracks the pose registers, which the PC rewrites without a new sequence.
    if (servo) servo_target = c.target;
    if (c.sequence != last_sequence) {
      last_sequence = c.sequence;
      execute(c);
    }
  }

  void write_outputs() {
    out_int[regs::kOutAckSequence] = ack_sequence;
    out_int[regs::kOutProgramState] = static_cast<std::int32_t>(program_state);
    out_int[regs::kOutContractVersion] = program_running ? program_contract : 0;
    out_int[regs::kOutErrorCode] = static_cast<std::int32_t>(program_error);
    out_int[regs::kOutValveState] = static_cast<std::int32_t>(valve_state);
    modbus::UrRobotState st;
    st.tcp_pose = ur_pose_from_isometry(flange);
    st.q_rad = q;
    const arm::SafetyStatus status = safety.safety_status();
    const arm::RobotMode mode = safety.robot_mode();
    st.robot_mode = static_cast<modbus::UrRobotMode>(ur_robot_mode(mode));
    st.safety_mode = static_cast<modbus::UrSafetyMode>(ur_safety_mode(status));
    st.power_on = mode == arm::RobotMode::power_on || mode == arm::RobotMode::idle ||
                  mode == arm::RobotMode::backdrive || mode == arm::RobotMode::running;
    st.protective_stopped = arm::is_protective_stop(status);
    st.emergency_stopped = arm::is_emergency_stop(status);
    st.safety_signal_stop = arm::is_safeguard_stop(status);
    st.controller_version_major = static_cast<std::uint16_t>(options.controller_version.major);
    st.controller_version_minor = static_cast<std::uint16_t>(options.controller_version.minor);
    try {
      modbus->set_robot_state(st);
    } catch (const Error& e) {
      spdlog::debug("sim: modbus state not encodable: {}", e.what());
    }
    // Then the program's registers, as the script writes them: the ack last
    // (error, then state, then ack), so a reader that sees the new ack sees its
    // state and error; and after UR's safety registers above, so a reader that
    // sees an error caused by a stop (contract first, then the robot state, as
    // the PC polls) sees the stop too.
    modbus->write_general_purpose(regs::kMbValveState, static_cast<std::uint16_t>(valve_state));
    modbus->write_general_purpose(regs::kMbContractVersion, static_cast<std::uint16_t>(out_int[regs::kOutContractVersion]));
    modbus->write_general_purpose(regs::kMbErrorCode, static_cast<std::uint16_t>(program_error));
    modbus->write_general_purpose(regs::kMbProgramState, static_cast<std::uint16_t>(program_state));
    modbus->write_general_purpose(regs::kMbAckSequence, static_cast<std::uint16_t>(ack_sequence & 0xFFFF));
  }

  /// The safety system stops the arm: it brakes within its stop distance (modelled
  /// as at once), and a command in progress fails as on a protective stop.
  void halt() {
    halted = true;
    preempting.reset();
    servo.reset();
    motion.reset();
    v_lin.setZero();
    v_ang.setZero();
    qd = {};
    if (program_state == regs::ProgramState::moving) {
      program_state = regs::ProgramState::error;
      program_error = regs::ProgramError::protective_stop;
    }
  }

  void step(double dt_s) {
    t_s += dt_s * clock_rate;
    // The safety model may have changed since the last step (the Dashboard
    // server, a test, the operator): halt on the edge into a stop.
    const bool stopped = !motion_allowed(safety);
    if (stopped && !halted) halt();
    halted = stopped;
    run_program();
    if (servo) step_servo(dt_s);
    if (motion) {
      const MotionSample s = motion->sample(t_s - motion_start_s);
      flange = s.pose;
      if (s.q_rad) q = *s.q_rad;
      qd = s.qd_rad_s.value_or(JointVector{});
      v_lin = s.linear_velocity_m_s;
      v_ang = s.angular_velocity_rad_s;
      if (motion->done(t_s - motion_start_s)) {
        motion.reset();
        v_lin.setZero();
        v_ang.setZero();
        qd = {};
        if (preempting) {
          const CommandInputs next = *preempting;  // the arm is at rest now: start the waiting command
          preempting.reset();
          execute(next);
        } else if (program_state == regs::ProgramState::moving) {
          program_state = regs::ProgramState::done;
        }
      }
    }
    history.emplace_back(t_s, flange);
    while (history.size() > 4000) history.pop_front();
    write_outputs();
  }

  SimArmSnapshot snapshot_locked() const {
    SimArmSnapshot s;
    s.robot_time_s = t_s;
    s.flange = flange;
    s.q_rad = q;
    s.linear_velocity_m_s = v_lin;
    s.moving = motion != nullptr || servo.has_value();
    s.last_at_rest_robot_time_s = last_at_rest_s;
    s.protective_stop = halted;
    s.program_running = program_running;
    s.program_state = static_cast<int>(program_state);
    s.ack_sequence = ack_sequence;
    s.watchdog_trips = watchdog_trips;
    s.digital_output_bits = digital_output_bits;
    s.valve_state = static_cast<int>(valve_state);
    if (servo) s.servo_target = isometry_from_ur_pose(servo_target);
    return s;
  }

  void control_loop() {
    const double dt = 1.0 / options.cycle_hz;
    auto next = std::chrono::steady_clock::now();
    while (!quit) {
      next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(dt));
      std::this_thread::sleep_until(next);
      SimArmSnapshot snap;
      std::function<void(const SimArmSnapshot&)> callback;
      {
        std::lock_guard lock(mutex);
        step(dt);
        if (std::all_of(qd.begin(), qd.end(), [](double v) { return v == 0.0; })) last_at_rest_s = t_s;
        step_nominal = next;
        last_cycle_ns.store(next.time_since_epoch().count());
        snap = snapshot_locked();
        callback = step_callback;
      }
      if (callback) callback(snap);
      // Fell far behind (debugger, overloaded machine): resynchronise rather than burst.
      if (std::chrono::steady_clock::now() - next > std::chrono::milliseconds(100)) next = std::chrono::steady_clock::now();
    }
  }

  void start_program(const ScriptHeader& h) {
    // A new program replaces the running one, and with it whatever motion the
    // old one was executing: on the controller the old program's motion is
    // aborted and the arm brakes. (A motion outliving its program kept the arm
    // descending through a reconnect in the fault campaign.)
    if (motion || servo) brake(options.max_linear_accel_m_s2);
    program_running = true;
    program_link = h.link;
    program_contract = h.contract_version;
    script_watchdog_ms = h.watchdog_ms;
    watchdog_tripped = false;
    // The script's start: the valve output driven vented and latched until the PC writes vent.
    drive_valve_output(false);  // the previous program's output, if it had one
    valve_wiring = h.valve;
    drive_valve_output(false);
    valve_state = valve_wiring.output == ScriptValveOutput::none ? regs::ValveOutput::not_wired
                                                                 : regs::ValveOutput::watchdog_vented;
    const CommandInputs c = read_commands();
    last_sequence = c.sequence;  // a stale command left in the registers is never executed
    last_heartbeat = c.heartbeat;
    last_heartbeat_change_s = t_s;
    ack_sequence = 0;
    program_state = regs::ProgramState::idle;
    program_error = regs::ProgramError::none;
  }

  // The script port keeps an upload in memory until it is complete. softpick's
  // program is some tens of KiB; 1 MiB is far above any real URScript program
  // and bounds what one sender can make the simulator hold.
  static constexpr std::size_t kMaxScriptBytes = std::size_t{1} << 20;
  // A sender that trickles bytes would otherwise hold the (single) script port
  // forever, each byte resetting the 0.5 s idle wait.
  static constexpr std::chrono::seconds kScriptUploadDeadline{10};

  void script_loop() {
    while (!quit) {
      std::optional<net::TcpSocket> conn;
      try {
        conn = script_listener.accept(0.1);
      } catch (const Error& e) {
        if (!quit) spdlog::warn("sim: script port: {}", e.what());
        continue;
      }
      if (!conn) continue;
      std::string text;
      std::array<std::uint8_t, 4096> buf{};
      const auto upload_deadline = std::chrono::steady_clock::now() + kScriptUploadDeadline;
      std::string refusal;
      try {
        for (;;) {
          const auto n = conn->recv_some(buf, 0.5);
          if (!n || *n == 0) break;  // idle or closed: the script is complete
          if (text.size() + *n > kMaxScriptBytes) {
            refusal = fmt::format("more than {} bytes (the limit of an upload)", kMaxScriptBytes);
            break;
          }
          text.append(reinterpret_cast<const char*>(buf.data()), *n);
          if (std::chrono::steady_clock::now() > upload_deadline) {
            refusal = fmt::format("still sending after {} s", std::chrono::duration<double>(kScriptUploadDeadline).count());
            break;
          }
        }
      } catch (const Error& e) {
        spdlog::warn("sim: script upload from {} failed: {}", conn->peer(), e.what());
        continue;
      }
      if (!refusal.empty()) {
        // Closing (conn goes out of scope) tells the sender; the running program is left as it is.
        spdlog::warn("sim: script upload from {} refused: {}; connection closed", conn->peer(), refusal);
        continue;
      }
      try {
        const ScriptHeader h = parse_script_header(text, "uploaded script");
        std::lock_guard lock(mutex);
        // A new program replaces the running one, as on the robot.
        if (motion) brake(options.max_linear_accel_m_s2);
        start_program(h);
        spdlog::info("sim: robot program started ({} bytes, contract v{}, link {}, watchdog {} ms, valve output {})",
                     text.size(), h.contract_version, to_string(h.link), h.watchdog_ms, describe(h.valve));
      } catch (const Error& e) {
        spdlog::warn("sim: script refused: {}", e.what());
      }
    }
  }
};

SimController::SimController(SimControllerOptions options) : impl_(std::make_unique<Impl>()) {
  auto& d = *impl_;
  d.options = options;
  d.flange = isometry_from_ur_pose(options.initial_flange_pose);
  // Elbow up, wrist down: the usual UR picking configuration over a table.
  const JointVector seed{1.57, -1.57, 1.57, -1.57, -1.57, 0.0};
  d.q = d.kinematics.closest_ik(d.flange, seed);  // the reported pose stays exactly the configured one
  if (!std::isfinite(options.clock_offset_s) || !std::isfinite(options.clock_drift_ppm) ||
      std::abs(options.clock_drift_ppm) > 1000)
    throw InputError(fmt::format("sim controller: clock offset {} s / drift {} ppm must be finite (|drift| ≤ 1000 ppm)",
                                 options.clock_offset_s, options.clock_drift_ppm));
  d.t_s = options.clock_offset_s;
  d.clock_rate = 1.0 + options.clock_drift_ppm * 1e-6;
  d.step_nominal = std::chrono::steady_clock::now();
  d.history.emplace_back(d.t_s, d.flange);

  ModbusServerOptions mb;
  mb.bind_address = options.bind_host;
  mb.port = options.modbus_port;
  d.modbus = std::make_unique<UrModbusServer>(mb);
  RtdeServerConfig rc;
  rc.bind_host = options.bind_host;
  rc.port = static_cast<std::uint16_t>(options.rtde_port);
  rc.controller_version = options.controller_version;
  d.rtde = std::make_unique<RtdeServer>(d, rc);
  d.script_listener = net::TcpListener::listen(options.bind_host, static_cast<std::uint16_t>(options.script_port));
  d.safety.set_robot_mode(arm::RobotMode::running);  // powered, brakes released, remote control, NORMAL
  DashboardServerConfig dc;
  dc.bind_host = options.bind_host;
  dc.port = static_cast<std::uint16_t>(options.dashboard_port);
  d.dashboard = std::make_unique<DashboardServer>(backend_for(d.safety), dc);
  if (options.program_preinstalled) {
    ScriptHeader h;
    h.contract_version = regs::kContractVersion;
    h.link = options.preinstalled_link == "modbus" ? ScriptLink::modbus : ScriptLink::rtde;
    h.watchdog_ms = options.preinstalled_watchdog_ms;
    h.valve = options.preinstalled_valve;
    d.start_program(h);
  }
  {
    std::lock_guard lock(d.mutex);
    d.write_outputs();
  }
  d.control_thread = std::thread([&d] { d.control_loop(); });
  d.script_thread = std::thread([&d] { d.script_loop(); });
}

SimController::~SimController() { stop(); }

void SimController::stop() {
  if (!impl_ || impl_->quit.exchange(true)) return;
  if (impl_->control_thread.joinable()) impl_->control_thread.join();
  impl_->script_listener.shutdown();
  if (impl_->script_thread.joinable()) impl_->script_thread.join();
  impl_->rtde->stop();
  impl_->modbus->stop();
  impl_->dashboard->stop();
}

int SimController::rtde_port() const { return impl_->rtde->port(); }
int SimController::modbus_port() const { return impl_->modbus->port(); }
int SimController::script_port() const { return impl_->script_listener.port(); }
int SimController::dashboard_port() const { return impl_->dashboard->port(); }
SimRobotSafety& SimController::safety() { return impl_->safety; }
const std::string& SimController::host() const { return impl_->options.bind_host; }

SimArmSnapshot SimController::snapshot() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->snapshot_locked();
}

double SimController::robot_time_s() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->t_s;
}

double SimController::true_robot_time_at(std::chrono::steady_clock::time_point at) const {
  std::lock_guard lock(impl_->mutex);
  return impl_->t_s + std::chrono::duration<double>(at - impl_->step_nominal).count() * impl_->clock_rate;
}

Eigen::Isometry3d SimController::flange_pose_at(double t) const {
  std::lock_guard lock(impl_->mutex);
  const auto& h = impl_->history;
  if (t <= h.front().first) return h.front().second;
  if (t >= h.back().first) return h.back().second;
  const auto it = std::lower_bound(h.begin(), h.end(), t, [](const auto& e, double x) { return e.first < x; });
  const auto& b = *it;
  const auto& a = *(it - 1);
  const double u = (t - a.first) / (b.first - a.first);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = (1 - u) * a.second.translation() + u * b.second.translation();
  T.linear() = Eigen::Quaterniond(a.second.linear()).slerp(u, Eigen::Quaterniond(b.second.linear())).toRotationMatrix();
  return T;
}

void SimController::set_step_callback(std::function<void(const SimArmSnapshot&)> callback) {
  std::lock_guard lock(impl_->mutex);
  impl_->step_callback = std::move(callback);
}

void SimController::trigger_protective_stop() {
  std::lock_guard lock(impl_->mutex);
  impl_->safety.trigger_protective_stop();
  if (!motion_allowed(impl_->safety)) impl_->halt();  // at once, not at the next step
}

void SimController::clear_protective_stop() {
  std::lock_guard lock(impl_->mutex);
  // The operator on the pendant: no 5 s rule. The arm moves again from the next step.
  if (arm::is_protective_stop(impl_->safety.safety_status()))
    impl_->safety.force_safety_status(arm::SafetyStatus::normal);
}

void SimController::drop_connections() {
  impl_->rtde->drop_all_connections();
  impl_->modbus->drop_all_connections();
}

void SimController::stall_for(double duration_s) {
  impl_->rtde->stall_for(duration_s);
  impl_->modbus->stall_for(std::chrono::milliseconds(static_cast<long>(duration_s * 1e3)));
}

void SimController::tear_modbus_writes(std::optional<std::chrono::microseconds> gap_between_words) {
  impl_->modbus->set_word_by_word_writes(gap_between_words);
}

void SimController::refuse_next_recipe() { impl_->rtde->refuse_next_recipe(); }

void SimController::stop_program() {
  std::lock_guard lock(impl_->mutex);
  impl_->program_running = false;
  impl_->brake(impl_->options.max_linear_accel_m_s2);
}

}  // namespace softpick::sim
