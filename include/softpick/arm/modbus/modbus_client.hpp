#pragma once
// Modbus TCP link to the UR controller's Modbus server (libmodbus 3.1), plus the
// pure encoders/decoders for UR's register formats and softpick's command block.
//
// Layers, as in the UR client libraries: ModbusClient moves 16-bit holding
// registers and knows nothing about their meaning; the free functions below
// turn registers into poses, joint positions and micro-unit values and back.
// The command-contract register numbers come from softpick/arm/register_map.hpp.
#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "softpick/core/pose.hpp"

// libmodbus' context, kept out of this header so users need no libmodbus include.
struct _modbus;

namespace softpick {

namespace modbus {

// ---- UR's fixed robot-state registers (read-only on the robot) ----------------
// From UR's "Modbus Server - 16377" register table (CB3 3.x / e-Series). They are
// UR's numbers, not the softpick contract, so the URScript never uses them; the
// TCP pose block is regs::kMbTcpPoseFirst. TODO(lead): move these next to
// kMbTcpPoseFirst in register_map.hpp so register numbers live in one place.
inline constexpr int kUrControllerVersionMajor = 256;
inline constexpr int kUrControllerVersionMinor = 257;
inline constexpr int kUrRobotMode = 258;             ///< UrRobotMode
inline constexpr int kUrIsPowerOnRobot = 260;        ///< 0/1
inline constexpr int kUrIsProtectiveStopped = 261;   ///< 0/1 (UR: "isSecurityStopped")
inline constexpr int kUrIsEmergencyStopped = 262;    ///< 0/1
inline constexpr int kUrIsTeachButtonPressed = 263;  ///< 0/1
inline constexpr int kUrIsPowerButtonPressed = 264;  ///< 0/1
inline constexpr int kUrIsSafetySignalStop = 265;    ///< 0/1 ("isSafetySignalSuchThatWeShouldStop")
inline constexpr int kUrSafetyMode = 266;            ///< UrSafetyMode
inline constexpr int kUrStatusFirst = kUrControllerVersionMajor;  ///< 256..266 as one block
inline constexpr int kUrStatusCount = kUrSafetyMode - kUrStatusFirst + 1;
/// 270..275: joint angle [mrad], unsigned, counted up from 0 within each turn,
/// i.e. in [0, 2π·1000]. Negative joint angles show up here as 2π·1000 − |q|.
inline constexpr int kUrJointAngleFirst = 270;
/// 320..325: revolution counter per joint, int16 (0 for q ∈ [0, 2π), 65535 = −1
/// for q ∈ [−2π, 0)); q = angle + revolutions·2π. Present from software 3.1.
inline constexpr int kUrJointRevolutionFirst = 320;
/// One read covering 270..325 gives angles and revolutions from the same instant.
inline constexpr int kUrJointBlockCount = kUrJointRevolutionFirst + 6 - kUrJointAngleFirst;
inline constexpr int kUrTcpPoseCount = 6;

/// UR robot modes as reported in register 258 (software 3.0 and later).
enum class UrRobotMode : std::int16_t {
  disconnected = 0,
  confirm_safety = 1,
  booting = 2,
  power_off = 3,
  power_on = 4,
  idle = 5,
  backdrive = 6,
  running = 7,
  updating_firmware = 8,
};

/// UR safety modes as reported in register 266 (12 and 13 are e-Series only).
enum class UrSafetyMode : std::int16_t {
  normal = 1,
  reduced = 2,
  protective_stop = 3,
  recovery = 4,
  safeguard_stop = 5,
  system_emergency_stop = 6,
  robot_emergency_stop = 7,
  violation = 8,
  fault = 9,
  validate_joint_id = 10,
  undefined = 11,
  automatic_mode_safeguard_stop = 12,
  system_three_position_enabling_stop = 13,
};

/// What UR's Modbus server says about the robot. UR's Modbus map has no
/// "program running" register (that lives in RTDE runtime_state); softpick's own
/// script reports its state in regs::kMbProgramState instead.
struct UrRobotState {
  UrPose tcp_pose{};                  ///< base frame [m, rad]; 0.1 mm / 1 mrad resolution
  std::array<double, 6> q_rad{};      ///< joint positions [rad], within ±2π; 1 mrad resolution
  UrRobotMode robot_mode = UrRobotMode::running;
  UrSafetyMode safety_mode = UrSafetyMode::normal;
  bool power_on = true;
  bool protective_stopped = false;
  bool emergency_stopped = false;
  bool safety_signal_stop = false;    ///< a safety input asks the robot to stop
  std::uint16_t controller_version_major = 5;
  std::uint16_t controller_version_minor = 11;
};

// ---- 16-bit words ---------------------------------------------------------------
/// Two's-complement reading of a register (0xFB2E → −1234).
constexpr std::int16_t int16_from_register(std::uint16_t reg) noexcept {
  return static_cast<std::int16_t>(reg);  // well defined (modular) since C++20
}
constexpr std::uint16_t register_from_int16(std::int16_t value) noexcept {
  return static_cast<std::uint16_t>(value);
}

/// Rounds value·scale to the nearest int16. Throws CommandRejected naming `what`,
/// the value and the representable range when it is non-finite or out of range.
std::int16_t int16_from_scaled(double value, double scale, std::string_view what);

// ---- 32-bit values in two registers, high word first -----------------------------
constexpr std::array<std::uint16_t, 2> registers_from_int32(std::int32_t value) noexcept {
  const auto u = static_cast<std::uint32_t>(value);
  return {static_cast<std::uint16_t>(u >> 16), static_cast<std::uint16_t>(u & 0xFFFFu)};
}
constexpr std::int32_t int32_from_registers(std::uint16_t high, std::uint16_t low) noexcept {
  return static_cast<std::int32_t>((static_cast<std::uint32_t>(high) << 16) | low);
}

/// value [base unit] → int32 micro-units (µm, µrad, µm/s…), rounded to nearest.
/// Throws CommandRejected naming `what` and the value when it is non-finite or
/// outside ±2147.483647 (int32 range / 1e6).
std::int32_t micro_from_value(double value, std::string_view what);
constexpr double value_from_micro(std::int32_t micro) noexcept { return static_cast<double>(micro) * 1e-6; }

/// Six int32 micro-unit values (x y z [µm], rx ry rz [µrad]) as 12 registers,
/// the layout of regs::kMbPoseFirst. Throws CommandRejected (per element, named).
std::array<std::uint16_t, 12> command_registers_from_pose(const UrPose& pose_m_rad);
UrPose pose_from_command_registers(const std::array<std::uint16_t, 12>& regs);

// ---- UR robot-state formats --------------------------------------------------------
/// Registers 400..405 (x y z [0.1 mm], rx ry rz [mrad], int16) → [m, rad].
UrPose tcp_pose_from_registers(const std::array<std::uint16_t, 6>& regs);
/// Inverse of tcp_pose_from_registers (for the simulated server). Throws
/// CommandRejected when a coordinate is outside ±3.2767 m or ±32.767 rad.
std::array<std::uint16_t, 6> registers_from_tcp_pose(const UrPose& pose_m_rad);

/// UR's joint-angle encoding: unsigned angle within the turn + signed turn count.
struct JointRegisters {
  std::array<std::uint16_t, 6> angle_mrad{};   ///< registers 270..275
  std::array<std::uint16_t, 6> revolutions{};  ///< registers 320..325 (int16)
};
std::array<double, 6> joint_positions_from_registers(const JointRegisters& regs);
/// Throws CommandRejected when a joint is non-finite or beyond ±32767 turns.
JointRegisters registers_from_joint_positions(const std::array<double, 6>& q_rad);

}  // namespace modbus

/// RAII Modbus TCP client over libmodbus. One outstanding request at a time; not
/// thread-safe (one owner thread). After a transport failure (timeout, reset) the
/// connection is closed so that a late reply can never be taken as the answer to
/// the next request; call reconnect() to resume.
class ModbusClient {
 public:
  ModbusClient() noexcept;
  ~ModbusClient();
  ModbusClient(ModbusClient&&) noexcept;
  ModbusClient& operator=(ModbusClient&&) noexcept;
  ModbusClient(const ModbusClient&) = delete;
  ModbusClient& operator=(const ModbusClient&) = delete;

  /// Connects to host:port (name or address; IPv4/IPv6). timeout_s (0, 60] bounds
  /// the connect and every later request. Throws InputError for a bad timeout or
  /// port, LinkError "modbus HOST:PORT: cannot connect: <libmodbus error>".
  void connect(const std::string& host, int port, double timeout_s);
  /// Closes and connects again to the last endpoint. Throws LinkError (also when
  /// connect() was never called).
  void reconnect();
  void close() noexcept;
  bool is_connected() const noexcept { return ctx_ != nullptr; }
  /// "host:port" of the last connect(), empty before.
  const std::string& endpoint() const noexcept { return endpoint_; }

  /// Reads `out.size()` holding registers starting at first_register, in one
  /// request (so the values come from one instant; at most 125).
  /// Throws CommandRejected (bad range, not sent), TimeoutError, ProtocolError
  /// (the server answered with an exception or garbage), LinkError; each names
  /// the endpoint and the register range.
  void read_registers(int first_register, std::span<std::uint16_t> out);
  std::vector<std::uint16_t> read_registers(int first_register, int count);
  template <std::size_t N>
  std::array<std::uint16_t, N> read_block(int first_register) {
    std::array<std::uint16_t, N> regs{};
    read_registers(first_register, std::span<std::uint16_t>(regs));
    return regs;
  }
  /// Writes values (1..123 registers) in one request. Throws as read_registers.
  void write_registers(int first_register, std::span<const std::uint16_t> values);

  double timeout_s() const noexcept { return timeout_s_; }

 private:
  struct Deleter {
    void operator()(_modbus* ctx) const noexcept;
  };
  [[noreturn]] void fail(const std::string& operation, int err);
  void require_connected(const std::string& operation) const;

  std::unique_ptr<_modbus, Deleter> ctx_;
  std::string host_;
  int port_ = 0;
  double timeout_s_ = 0.0;
  std::string endpoint_;
};

/// Reads UR's status block, joints and TCP pose (three requests) and decodes them.
/// Throws as ModbusClient::read_registers.
modbus::UrRobotState read_ur_robot_state(ModbusClient& client);
/// The same from the three register blocks as read (status, joint angles and
/// revolutions, TCP pose): pure, so the fuzz target decodes with this very code.
modbus::UrRobotState decode_ur_robot_state(const std::array<std::uint16_t, modbus::kUrStatusCount>& status,
                                           const std::array<std::uint16_t, modbus::kUrJointBlockCount>& joints,
                                           const std::array<std::uint16_t, modbus::kUrTcpPoseCount>& tcp);

}  // namespace softpick
