#include "softpick/arm/modbus/modbus_client.hpp"

#include <modbus/modbus.h>

#include <cerrno>
#include <cmath>
#include <fmt/format.h>
#include <limits>
#include <numbers>

#include "softpick/arm/register_map.hpp"
#include "softpick/core/errors.hpp"

namespace softpick {
namespace modbus {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr double kMetresPerTenthMm = 1e-4;
constexpr double kRadPerMrad = 1e-3;

// Names for error messages, spelled out so the success path formats nothing.
constexpr std::string_view kCommandPoseNames[6] = {"pose x", "pose y", "pose z", "pose rx", "pose ry", "pose rz"};
constexpr std::string_view kTcpPoseNames[6] = {"TCP x", "TCP y", "TCP z", "TCP rx", "TCP ry", "TCP rz"};

}  // namespace

std::int16_t int16_from_scaled(double value, double scale, std::string_view what) {
  const double scaled = std::round(value * scale);
  constexpr double lo = std::numeric_limits<std::int16_t>::min();
  constexpr double hi = std::numeric_limits<std::int16_t>::max();
  if (!std::isfinite(scaled) || scaled < lo || scaled > hi) {
    throw CommandRejected(fmt::format("{} = {} does not fit a 16-bit register (representable: {} .. {})",
                                      what, value, lo / scale, hi / scale));
  }
  return static_cast<std::int16_t>(scaled);
}

std::int32_t micro_from_value(double value, std::string_view what) {
  const double micro = std::round(value * 1e6);
  constexpr double lo = std::numeric_limits<std::int32_t>::min();
  constexpr double hi = std::numeric_limits<std::int32_t>::max();
  if (!std::isfinite(micro) || micro < lo || micro > hi) {
    throw CommandRejected(fmt::format(
        "{} = {} is outside the int32 micro-unit range [{:.6f}, {:.6f}]", what, value, lo * 1e-6, hi * 1e-6));
  }
  return static_cast<std::int32_t>(micro);
}

std::array<std::uint16_t, 12> command_registers_from_pose(const UrPose& pose_m_rad) {
  std::array<std::uint16_t, 12> regs{};
  for (std::size_t i = 0; i < 6; ++i) {
    const auto words = registers_from_int32(micro_from_value(pose_m_rad[i], kCommandPoseNames[i]));
    regs[2 * i] = words[0];
    regs[2 * i + 1] = words[1];
  }
  return regs;
}

UrPose pose_from_command_registers(const std::array<std::uint16_t, 12>& regs) {
  UrPose pose{};
  for (std::size_t i = 0; i < 6; ++i) pose[i] = value_from_micro(int32_from_registers(regs[2 * i], regs[2 * i + 1]));
  return pose;
}

UrPose tcp_pose_from_registers(const std::array<std::uint16_t, 6>& regs) {
  UrPose pose{};
  for (std::size_t i = 0; i < 3; ++i) pose[i] = int16_from_register(regs[i]) * kMetresPerTenthMm;
  for (std::size_t i = 3; i < 6; ++i) pose[i] = int16_from_register(regs[i]) * kRadPerMrad;
  return pose;
}

std::array<std::uint16_t, 6> registers_from_tcp_pose(const UrPose& pose_m_rad) {
  std::array<std::uint16_t, 6> regs{};
  for (std::size_t i = 0; i < 6; ++i) {
    const double scale = i < 3 ? 1.0 / kMetresPerTenthMm : 1.0 / kRadPerMrad;
    regs[i] = register_from_int16(int16_from_scaled(pose_m_rad[i], scale, kTcpPoseNames[i]));
  }
  return regs;
}

std::array<double, 6> joint_positions_from_registers(const JointRegisters& regs) {
  std::array<double, 6> q{};
  for (std::size_t i = 0; i < 6; ++i) {
    q[i] = regs.angle_mrad[i] * kRadPerMrad + int16_from_register(regs.revolutions[i]) * kTwoPi;
  }
  return q;
}

JointRegisters registers_from_joint_positions(const std::array<double, 6>& q_rad) {
  JointRegisters regs;
  for (std::size_t i = 0; i < 6; ++i) {
    const double q = q_rad[i];
    const double turns = std::isfinite(q) ? std::floor(q / kTwoPi) : std::numeric_limits<double>::quiet_NaN();
    if (!std::isfinite(turns) || turns < std::numeric_limits<std::int16_t>::min() ||
        turns > std::numeric_limits<std::int16_t>::max()) {
      throw CommandRejected(fmt::format("joint {} = {} rad cannot be encoded as UR joint registers", i, q));
    }
    // Angle within the turn, [0, 2π); rounding can give 6283 (= 2π) which UR
    // itself reports at the top of a turn, so it is kept rather than wrapped.
    const double angle_mrad = std::round((q - turns * kTwoPi) / kRadPerMrad);
    regs.angle_mrad[i] = static_cast<std::uint16_t>(angle_mrad);
    regs.revolutions[i] = register_from_int16(static_cast<std::int16_t>(turns));
  }
  return regs;
}

}  // namespace modbus

// ---- ModbusClient ------------------------------------------------------------------

namespace {

std::string range_text(int first, int count) {
  return count == 1 ? fmt::format("register {}", first) : fmt::format("registers {}..{}", first, first + count - 1);
}

// The server answered with a Modbus exception: the request was understood and
// refused, the connection stays in step.
bool is_modbus_exception(int err) { return err >= EMBXILFUN && err <= EMBXGTAR; }

// libmodbus' own protocol errors (bad CRC/data/exception, wrong unit id…).
bool is_libmodbus_protocol_error(int err) { return err > EMBXGTAR && err <= EMBBADSLAVE; }

void check_range(int first, int count, int max_count, const char* op) {
  if (count < 1 || count > max_count) {
    throw CommandRejected(fmt::format("modbus {} of {} registers at {}: count must be 1..{} (one request)", op,
                                      count, first, max_count));
  }
  if (first < 0 || first + count - 1 > 0xFFFF) {
    throw CommandRejected(fmt::format("modbus {} of {}: addresses must be within 0..65535", op,
                                      range_text(first, count)));
  }
}

}  // namespace

void ModbusClient::Deleter::operator()(_modbus* ctx) const noexcept {
  modbus_close(ctx);
  modbus_free(ctx);
}

ModbusClient::ModbusClient() noexcept = default;
ModbusClient::~ModbusClient() = default;
ModbusClient::ModbusClient(ModbusClient&&) noexcept = default;
ModbusClient& ModbusClient::operator=(ModbusClient&&) noexcept = default;

void ModbusClient::connect(const std::string& host, int port, double timeout_s) {
  if (!(timeout_s > 0.0) || timeout_s > 60.0) {
    throw InputError(fmt::format("modbus {}:{}: timeout_s = {} must be in (0, 60] s", host, port, timeout_s));
  }
  if (port < 1 || port > 65535) {
    throw InputError(fmt::format("modbus {}:{}: port must be 1..65535", host, port));
  }
  close();
  host_ = host;
  port_ = port;
  timeout_s_ = timeout_s;
  endpoint_ = fmt::format("{}:{}", host, port);

  // The _pi ("protocol independent") variant resolves names and IPv6, which the
  // plain modbus_new_tcp (dotted IPv4 only) does not.
  const std::string service = std::to_string(port);
  std::unique_ptr<_modbus, Deleter> ctx(modbus_new_tcp_pi(host.c_str(), service.c_str()));
  if (!ctx) {
    throw LinkError(fmt::format("modbus {}: cannot create context: {}", endpoint_, modbus_strerror(errno)));
  }
  const auto whole_s = static_cast<std::uint32_t>(timeout_s);
  const auto usec = static_cast<std::uint32_t>(std::lround((timeout_s - whole_s) * 1e6));
  // lround can carry to 1e6 µs, which libmodbus rejects.
  const std::uint32_t sec = usec >= 1000000u ? whole_s + 1 : whole_s;
  const std::uint32_t usec_clamped = usec >= 1000000u ? 0u : usec;
  if (modbus_set_response_timeout(ctx.get(), sec, usec_clamped) != 0) {
    throw LinkError(fmt::format("modbus {}: cannot set timeout {} s: {}", endpoint_, timeout_s, modbus_strerror(errno)));
  }
  errno = 0;
  if (modbus_connect(ctx.get()) != 0) {
    const int err = errno;
    throw LinkError(fmt::format("modbus {}: cannot connect: {}", endpoint_,
                                err != 0 ? modbus_strerror(err) : "host could not be resolved"));
  }
  ctx_ = std::move(ctx);
}

void ModbusClient::reconnect() {
  if (endpoint_.empty()) throw LinkError("modbus: reconnect() before any connect()");
  connect(host_, port_, timeout_s_);
}

void ModbusClient::close() noexcept { ctx_.reset(); }

void ModbusClient::require_connected(const std::string& operation) const {
  if (!ctx_) {
    throw LinkError(fmt::format("modbus {}: {}: not connected", endpoint_.empty() ? "(none)" : endpoint_, operation));
  }
}

void ModbusClient::fail(const std::string& operation, int err) {
  const std::string what = fmt::format("modbus {}: {}: {}", endpoint_, operation, modbus_strerror(err));
  if (is_modbus_exception(err)) throw ProtocolError(what);
  // Anything else may leave a reply in flight or the stream out of step with our
  // requests: drop the connection so a late answer is never matched to the next
  // request.
  close();
  if (err == ETIMEDOUT) throw TimeoutError(what, timeout_s_);
  if (is_libmodbus_protocol_error(err)) throw ProtocolError(what);
  throw LinkError(what);
}

void ModbusClient::read_registers(int first_register, std::span<std::uint16_t> out) {
  const int count = static_cast<int>(out.size());
  check_range(first_register, count, MODBUS_MAX_READ_REGISTERS, "read");
  const std::string op = "read of " + range_text(first_register, count);
  require_connected(op);
  const int rc = modbus_read_registers(ctx_.get(), first_register, count, out.data());
  if (rc != count) fail(op, rc < 0 ? errno : EMBBADDATA);
}

std::vector<std::uint16_t> ModbusClient::read_registers(int first_register, int count) {
  check_range(first_register, count, MODBUS_MAX_READ_REGISTERS, "read");
  std::vector<std::uint16_t> regs(static_cast<std::size_t>(count));
  read_registers(first_register, std::span<std::uint16_t>(regs));
  return regs;
}

void ModbusClient::write_registers(int first_register, std::span<const std::uint16_t> values) {
  const int count = static_cast<int>(values.size());
  check_range(first_register, count, MODBUS_MAX_WRITE_REGISTERS, "write");
  const std::string op = "write of " + range_text(first_register, count);
  require_connected(op);
  const int rc = modbus_write_registers(ctx_.get(), first_register, count, values.data());
  if (rc != count) fail(op, rc < 0 ? errno : EMBBADDATA);
}

modbus::UrRobotState read_ur_robot_state(ModbusClient& client) {
  using namespace modbus;
  const auto status = client.read_block<kUrStatusCount>(kUrStatusFirst);
  const auto joints = client.read_block<kUrJointBlockCount>(kUrJointAngleFirst);
  const auto tcp = client.read_block<kUrTcpPoseCount>(regs::kMbTcpPoseFirst);
  return decode_ur_robot_state(status, joints, tcp);
}

modbus::UrRobotState decode_ur_robot_state(const std::array<std::uint16_t, modbus::kUrStatusCount>& status,
                                           const std::array<std::uint16_t, modbus::kUrJointBlockCount>& joints,
                                           const std::array<std::uint16_t, modbus::kUrTcpPoseCount>& tcp) {
  using namespace modbus;
  auto at = [&](int reg) { return status[static_cast<std::size_t>(reg - kUrStatusFirst)]; };
  UrRobotState s;
  s.controller_version_major = at(kUrControllerVersionMajor);
  s.controller_version_minor = at(kUrControllerVersionMinor);
  s.robot_mode = static_cast<UrRobotMode>(int16_from_register(at(kUrRobotMode)));
  s.power_on = at(kUrIsPowerOnRobot) != 0;
  s.protective_stopped = at(kUrIsProtectiveStopped) != 0;
  s.emergency_stopped = at(kUrIsEmergencyStopped) != 0;
  s.safety_signal_stop = at(kUrIsSafetySignalStop) != 0;
  s.safety_mode = static_cast<UrSafetyMode>(int16_from_register(at(kUrSafetyMode)));

  JointRegisters jr;
  for (std::size_t i = 0; i < 6; ++i) {
    jr.angle_mrad[i] = joints[i];
    jr.revolutions[i] = joints[static_cast<std::size_t>(kUrJointRevolutionFirst - kUrJointAngleFirst) + i];
  }
  s.q_rad = joint_positions_from_registers(jr);
  s.tcp_pose = tcp_pose_from_registers(tcp);
  return s;
}

}  // namespace softpick
