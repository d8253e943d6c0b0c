#pragma once
// A simulated UR Modbus TCP server (libmodbus 3.1) for tests and softpick-sim.
//
// It holds registers 0..1023 like the robot: UR's read-only robot-state
// registers (encoded from what the owner — the simulated controller — sets with
// set_robot_state) and the general-purpose registers 128..255 that clients and
// the owner both read and write. Like UR's server it serves several clients at
// once and refuses client writes outside 128..255 with ILLEGAL DATA ADDRESS.
//
// One thread runs a select() loop over the listening socket, every client and a
// wake-up pipe; the register image is shared with the owner under a mutex, so a
// multi-register client write is seen by the owner all or nothing (unless
// set_word_by_word_writes asks for torn writes). The mutex is
// never held across a socket operation, and no client can hold the loop: sockets
// are non-blocking, each client's bytes are buffered until a whole request is in,
// a request must be complete within request_timeout_s of its first byte (a client
// that trickles is dropped), and a client that does not read its answers (its
// socket buffer full) is dropped rather than waited for.
#include <array>
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "softpick/arm/modbus/modbus_client.hpp"

namespace softpick {

struct ModbusServerOptions {
  std::string bind_address = "127.0.0.1";  ///< IPv4 address to listen on
  int port = 5020;                         ///< 0 = an ephemeral port (see UrModbusServer::port())
  int max_clients = 8;                     ///< further connections are accepted and closed at once
  /// From the first byte of a request to its last [s]; a client slower than this
  /// is dropped. A request is at most 260 bytes, sent in one go by any real client.
  double request_timeout_s = 1.0;
};

class UrModbusServer {
 public:
  static constexpr int kRegisterCount = 1024;  ///< holding registers 0..1023

  /// Binds, listens and starts serving. Throws LinkError naming address:port and
  /// the errno text when the socket cannot be bound (e.g. port in use).
  explicit UrModbusServer(ModbusServerOptions options = {});
  /// Stops and joins; never throws.
  ~UrModbusServer();
  UrModbusServer(const UrModbusServer&) = delete;
  UrModbusServer& operator=(const UrModbusServer&) = delete;

  /// The port actually listened on (the kernel's choice when options.port == 0).
  int port() const noexcept;
  /// Closes every connection and the listening socket and joins the thread.
  /// Idempotent; never throws.
  void stop() noexcept;

  // ---- owner (simulated controller) side, thread-safe -------------------------------
  /// Encodes the robot state into UR's registers (256..266, 270..275, 320..325,
  /// 400..405), atomically with respect to client reads. Throws CommandRejected
  /// (nothing written) when a value does not fit UR's format.
  void set_robot_state(const modbus::UrRobotState& state);
  /// General-purpose registers 128..255. Throw InputError naming the address when
  /// it (or the block) is outside 128..255.
  std::uint16_t read_general_purpose(int reg) const;
  std::vector<std::uint16_t> read_general_purpose(int first_reg, int count) const;
  void write_general_purpose(int reg, std::uint16_t value);
  void write_general_purpose(int first_reg, const std::vector<std::uint16_t>& values);
  /// Any register 0..1023 as a client would read it (test inspection).
  std::uint16_t read_register(int reg) const;

  // ---- fault injection -------------------------------------------------------------
  /// Closes every client connection now (the listener stays open, so clients can
  /// reconnect). Returns once the server thread has closed them.
  void drop_all_connections();
  /// For `duration` from now, requests are read and never answered, as from a
  /// hung controller; clients see their response timeout.
  void stall_for(std::chrono::milliseconds duration);
  /// With a gap, each write-multiple request is stored one word at a time,
  /// ascending, `gap` apart and visible to the owner in between (a torn write,
  /// as on a controller that applies a request while its program reads);
  /// nullopt (the default) stores each request whole.
  void set_word_by_word_writes(std::optional<std::chrono::microseconds> gap);

  // ---- statistics ------------------------------------------------------------------
  int connection_count() const;
  std::uint64_t requests_answered() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace softpick
