#pragma once
// The command contract between softpick and the robot-side program
// (firmware/softpick.script). The numbers are written down here, as named globals
// at the top of the script (each tagged "# regs::kName"), and in the table of
// firmware/README.md; tests/arm/test_register_map.cpp parses script and README
// and fails when any of the three disagrees, or when a constant added here is
// missing there.
//
// RTDE: the external-client register range, input/output int and double
// registers 24–47 (UR reserves 0–23 for fieldbus adapters and 48+ for URCaps).
// Modbus TCP: UR's general-purpose registers 128–255 (16-bit, read by the script
// with read_port_register/write_port_register).
#include <cstdint>

namespace softpick::regs {

/// Bumped whenever the meaning of a register changes. The script reports it on
/// kOutContractVersion and the controller refuses to drive a script with another.
inline constexpr int kContractVersion = 5;

enum class CommandCode : std::int32_t {
  none = 0,
  move_linear = 1,  ///< movel to target pose (speed m/s, acceleration m/s²)
  move_joint = 2,   ///< movej to target pose via IK (speed rad/s, acceleration rad/s²)
  stop = 3,         ///< stopl at the given acceleration
  servo_linear = 4, ///< track a moving target (belt-following descent), speed m/s
};

enum class ProgramState : std::int32_t {
  idle = 0,       ///< waiting for a command
  moving = 1,     ///< executing the acknowledged command
  done = 2,       ///< acknowledged command finished
  error = 3,      ///< acknowledged command failed (see kOutErrorCode)
  watchdog = 4,   ///< heartbeat lapsed: arm stopped, waiting for a new sequence
};

/// The gripper valve on a robot digital output (valve.kind robot_output), as the
/// program reports it.
enum class ValveOutput : std::int32_t {
  vented = 0,     ///< output de-energised
  energised = 1,  ///< output energised (fingers closing / holding)
  not_wired = 2,  ///< the program was uploaded without a valve output
  /// vented by the watchdog; stays vented until the PC writes vent (0) again,
  /// so a stale "energise" in the register cannot re-inflate after the lapse
  watchdog_vented = 3,
};

enum class ProgramError : std::int32_t {
  none = 0,
  unreachable = 1,       ///< no inverse-kinematics solution
  bad_command = 2,       ///< unknown command code or invalid values
  protective_stop = 3,   ///< motion interrupted by a protective stop
};

// ---- RTDE (input = PC → robot, output = robot → PC) ---------------------------
inline constexpr int kRtdeFirstRegister = 24;
inline constexpr int kRtdeLastRegister = 47;

// input_int_register_N
inline constexpr int kInCommandCode = 24;
inline constexpr int kInSequence = 25;   ///< incremented per command; the script acts on a change
inline constexpr int kInHeartbeat = 26;  ///< incremented every controller cycle; the watchdog watches it
/// Watchdog timeout [ms]; 0 = keep the one baked into the script at upload. The
/// script only ever shortens its timeout with this value, never lengthens it.
inline constexpr int kInWatchdogTimeoutMs = 27;
/// Valve output wanted: 1 = energise, 0 = vent (robot_output valves only).
inline constexpr int kInValve = 28;
// input_double_register_N
inline constexpr int kInPoseFirst = 24;  ///< 24..29: target x y z [m] rx ry rz [rad]
inline constexpr int kInSpeed = 30;      ///< m/s (linear) or rad/s (joint)
inline constexpr int kInAcceleration = 31;  ///< m/s² (linear) or rad/s² (joint)

// output_int_register_N
inline constexpr int kOutAckSequence = 24;
inline constexpr int kOutProgramState = 25;
inline constexpr int kOutContractVersion = 26;
inline constexpr int kOutErrorCode = 27;
inline constexpr int kOutValveState = 28;  ///< ValveOutput: the output as the program drives it

// ---- Modbus TCP general-purpose registers (16-bit) ---------------------------
// Values wider than 16 bits are two registers, high word first, as int32 in
// micro-units (µm, µrad, µm/s, µm/s²): ±2147 m range, 1 µm resolution.
inline constexpr int kMbFirstRegister = 128;
inline constexpr int kMbLastRegister = 255;

inline constexpr int kMbCommandCode = 128;
inline constexpr int kMbSequence = 129;   ///< 16-bit, wraps at 65536
inline constexpr int kMbHeartbeat = 130;  ///< 16-bit, wraps at 65536
inline constexpr int kMbPoseFirst = 131;  ///< 131..142: six int32 (µm, µrad)
inline constexpr int kMbSpeed = 143;      ///< 143..144: int32 µm/s or µrad/s
inline constexpr int kMbAcceleration = 145;  ///< 145..146: int32 µm/s² or µrad/s²
inline constexpr int kMbWatchdogTimeoutMs = 147;  ///< 16-bit [ms], as kInWatchdogTimeoutMs
inline constexpr int kMbValve = 148;  ///< as kInValve
/// The command block's seqlock (16-bit, wraps): the PC makes it odd, writes
/// 128..148, then makes it even. The script takes a block read only when the
/// generation was even before it and is unchanged after it, so no read mixes
/// two writes, whatever order the controller applies a request's words in.
inline constexpr int kMbGeneration = 149;

inline constexpr int kMbAckSequence = 160;
inline constexpr int kMbProgramState = 161;
inline constexpr int kMbContractVersion = 162;
inline constexpr int kMbErrorCode = 163;
inline constexpr int kMbValveState = 164;  ///< as kOutValveState

// ---- UR's fixed Modbus robot-state registers (read-only) ---------------------
inline constexpr int kMbTcpPoseFirst = 400;  ///< 400..402 x y z [0.1 mm], 403..405 rx ry rz [mrad], int16

}  // namespace softpick::regs
