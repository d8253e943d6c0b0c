#pragma once
// The RTDE interface of the simulated UR controller (softpick-sim, tests): a TCP
// server speaking RTDE protocol 1 and 2 closely enough that UR's own clients
// (the Python rtde library, ur_client_library, softpick's RtdeClient) connect.
//
// - Serves several clients at once (one reader and one streaming thread each).
// - Validates recipes against the standard catalogue (arm/rtde/variables.hpp):
//   NOT_FOUND for unknown names; IN_USE when another client owns an input.
// - Streams each client's output recipe at its requested frequency, clamped to
//   max_frequency_hz with a warning text message, on an absolute schedule
//   (sleep_until start + k·period): no drift, and slots missed during a stall are
//   skipped as the real controller skips packages, never bunched.
// - Values come from the owner's RtdeDataSource; calls into it are serialised by
//   the server, so the data source needs no locking of its own against the server.
// - Fault injection for tests: drop connections, stall, refuse the next recipe,
//   push text messages.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "softpick/arm/rtde/protocol.hpp"

namespace spdlog {
class logger;
}

namespace softpick::sim {

/// What the simulated controller exposes over RTDE. read() is called for each
/// variable of an output recipe whenever a package is built and must return a
/// value of the catalogue type of that name (a wrong type or an exception ends
/// that client's session with an EXCEPTION text message); write() is called for
/// each variable of every input data package received.
class RtdeDataSource {
 public:
  virtual ~RtdeDataSource() = default;
  virtual arm::rtde::RtdeValue read(std::string_view name) = 0;
  virtual void write(std::string_view name, const arm::rtde::RtdeValue& value) = 0;
  /// The PC instant of the newest control cycle, if the source runs one: the
  /// stream is then phase-locked to it, each package sent just after a cycle
  /// (as a UR controller sends the state of the cycle it just ran), so its
  /// timestamp is its data's time, not a cycle older. Must not block.
  virtual std::optional<std::chrono::steady_clock::time_point> last_cycle() const { return std::nullopt; }
};

struct RtdeServerConfig {
  /// Address to bind; loopback by default so a test never listens on a network.
  std::string bind_host = "127.0.0.1";
  /// 0 = an ephemeral port (see RtdeServer::port()); a real controller uses 30004.
  std::uint16_t port = 0;
  /// Highest protocol version accepted (1 = behave like an old controller).
  std::uint16_t max_protocol_version = 2;
  arm::rtde::ControllerVersion controller_version{5, 15, 0, 0};
  /// Output frequency ceiling [Hz]; e-Series runs its control loop at 500 Hz.
  double max_frequency_hz = 500.0;
  /// Output frequency of protocol-1 clients, which cannot choose one [Hz].
  double v1_frequency_hz = 125.0;
  /// A client that does not take a package within this time is dropped [s].
  double send_timeout_s = 1.0;
  /// Clients served at once; a further one is accepted and closed at once, so a
  /// client that leaks connections cannot take every thread and descriptor.
  /// UR's controller serves a handful of RTDE clients; 8 leaves room for
  /// softpick, a monitoring tool and reconnects in flight.
  std::size_t max_sessions = 8;
  /// A session that is not streaming (no START, or paused) and has sent nothing
  /// for this long is dropped [s]; 0 = never. A streaming client may stay silent
  /// (it only reads), and a dead one is caught by send_timeout_s instead.
  double idle_timeout_s = 10.0;
  /// When accept() fails for want of file descriptors (EMFILE, ENFILE), the
  /// pending connection stays queued and the listener stays readable: the accept
  /// loop pauses this long before trying again instead of spinning [s].
  double accept_backoff_s = 0.05;
  /// Where warnings go; nullptr = spdlog's default logger.
  std::shared_ptr<spdlog::logger> logger;
};

/// How refuse_next_recipe() answers.
enum class RecipeRefusal {
  not_found,     ///< every variable answered NOT_FOUND, recipe id 0
  recipe_id_0,   ///< the real types but recipe id 0 (a generic failure)
};

class RtdeServer {
 public:
  /// Binds and starts serving. `source` must outlive the server. Throws LinkError
  /// when the address cannot be bound.
  RtdeServer(RtdeDataSource& source, RtdeServerConfig config = {});
  /// stop().
  ~RtdeServer();
  RtdeServer(const RtdeServer&) = delete;
  RtdeServer& operator=(const RtdeServer&) = delete;

  /// The bound port (the ephemeral one when configured with 0).
  std::uint16_t port() const;
  const std::string& host() const;

  /// Closes every connection and the listener, joins all threads. Idempotent.
  void stop();

  /// Clients currently connected.
  std::size_t client_count() const;
  /// Output packages sent to all clients since construction.
  std::uint64_t packages_sent() const;
  /// Input data packages received from all clients since construction.
  std::uint64_t packages_received() const;
  /// Connections closed at once because max_sessions were being served.
  std::uint64_t sessions_refused() const;
  /// Sessions dropped by idle_timeout_s.
  std::uint64_t sessions_idle_dropped() const;
  /// Times the accept loop backed off because the process ran out of descriptors.
  std::uint64_t accept_backoffs() const;

  // ---- fault injection -----------------------------------------------------------
  /// Closes every client connection (the listener stays open: clients may reconnect).
  void drop_all_connections();
  /// Stops sending output packages to every client for duration_s [s]; the
  /// schedule keeps running, so the slots in between are lost, not delayed.
  void stall_for(double duration_s);
  /// The next setup request (outputs or inputs, any client) is refused.
  void refuse_next_recipe(RecipeRefusal how = RecipeRefusal::not_found);
  /// Sends a text message to every connected client (in each one's protocol version).
  void broadcast_text_message(const arm::rtde::TextMessage& message);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace softpick::sim
