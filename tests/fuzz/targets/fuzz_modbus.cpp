// Modbus register decoding: arbitrary register values as UR's Modbus server and
// the robot program would report them, decoded into an ArmState exactly as the
// Modbus transport's poll loop does (src/arm/links/modbus_transport.cpp keeps
// that mapping in a private class that needs a live connection, so this repeats
// it over the same public decoders of arm/modbus/modbus_client.hpp, those that
// read_ur_robot_state uses), plus the command-block decoder the simulated
// server uses. Names every mode/state for messages. Checks: the decoders never
// throw; TCP and command poses re-encode to the same registers; decoded joint
// positions within UR's documented range re-encode to the same registers.
#include <array>
#include <cmath>
#include <cstring>

#include "fuzz_support.hpp"
#include "softpick/arm/arm_state.hpp"
#include "softpick/arm/modbus/modbus_client.hpp"
#include "softpick/arm/register_map.hpp"

using namespace softpick;
using namespace softpick::modbus;
namespace fz = softpick::fuzz;

namespace {
constexpr std::size_t kContractCount = regs::kMbValveState - regs::kMbAckSequence + 1;
constexpr std::size_t kTotal = kUrStatusCount + kUrJointBlockCount + kUrTcpPoseCount + kContractCount + 12;
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::array<std::uint16_t, kTotal> r{};
  for (std::size_t i = 0; i < kTotal && 2 * i + 1 < size; ++i)
    r[i] = static_cast<std::uint16_t>((data[2 * i] << 8) | data[2 * i + 1]);
  std::size_t at = 0;
  auto take = [&](auto& block) {
    for (auto& v : block) v = r[at++];
  };
  std::array<std::uint16_t, kUrStatusCount> status{};
  std::array<std::uint16_t, kUrJointBlockCount> joints{};
  std::array<std::uint16_t, kUrTcpPoseCount> tcp{};
  std::array<std::uint16_t, kContractCount> c{};
  std::array<std::uint16_t, 12> command{};
  take(status), take(joints), take(tcp), take(c), take(command);

  // read_ur_robot_state's decoding, the product's own function.
  const UrRobotState st = softpick::decode_ur_robot_state(status, joints, tcp);

  // ModbusTransport::poll (src/arm/links/modbus_transport.cpp)
  ArmState s;
  s.tcp_pose = st.tcp_pose;
  s.q_rad = st.q_rad;
  s.robot_mode = static_cast<int>(st.robot_mode);
  s.safety_mode = static_cast<int>(st.safety_mode);
  s.protective_stop = st.protective_stopped || st.emergency_stopped ||
                      (st.safety_mode != UrSafetyMode::normal && st.safety_mode != UrSafetyMode::reduced);
  s.ack_sequence = c[regs::kMbAckSequence - regs::kMbAckSequence];
  s.program_state = static_cast<regs::ProgramState>(c[regs::kMbProgramState - regs::kMbAckSequence]);
  s.contract_version = c[regs::kMbContractVersion - regs::kMbAckSequence];
  s.program_error = static_cast<regs::ProgramError>(c[regs::kMbErrorCode - regs::kMbAckSequence]);
  s.valve_output = static_cast<regs::ValveOutput>(c[regs::kMbValveState - regs::kMbAckSequence]);

  fz::guard([&] {
    // What the arm prints about a state (logs, `softpick arm status`).
    (void)to_string(s.program_state);
    (void)to_string(s.program_error);
    (void)to_string(s.valve_output);
    (void)robot_mode_name(s.robot_mode);
    (void)safety_mode_name(s.safety_mode);
  });

  for (double v : s.tcp_pose) FUZZ_CHECK(std::isfinite(v));
  for (double v : s.q_rad) FUZZ_CHECK(std::isfinite(v));
  FUZZ_CHECK(registers_from_tcp_pose(s.tcp_pose) == tcp);

  // Joint angles as UR reports them: [0, 2π·1000] mrad within the turn.
  bool in_range = true;
  for (std::size_t i = 0; i < 6; ++i) in_range = in_range && joints[i] <= 6283;  // the angle words
  if (in_range) {
    fz::guard([&] {
      const auto back = registers_from_joint_positions(s.q_rad);
      const auto again = joint_positions_from_registers(back);
      for (std::size_t i = 0; i < 6; ++i) FUZZ_CHECK(std::abs(again[i] - s.q_rad[i]) <= 1e-3);
    });
  }

  // The command block (regs::kMbPoseFirst..): what the simulated controller decodes.
  const UrPose target = pose_from_command_registers(command);
  for (double v : target) FUZZ_CHECK(std::isfinite(v));
  FUZZ_CHECK(command_registers_from_pose(target) == command);
  for (std::size_t i = 0; i < 6; ++i) {
    FUZZ_CHECK(value_from_micro(int32_from_registers(command[2 * i], command[2 * i + 1])) == target[i]);
  }
  return 0;
}
