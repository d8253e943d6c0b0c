#pragma once
// One RTDE client's requests as the simulated controller handles them, without
// sockets or threads: sim/rtde_server.cpp's session feeds it the bytes it
// receives and implements RtdeSessionHost (its socket, the server-wide input
// ownership and the data source); the fuzz target (tests/fuzz/targets/
// fuzz_rtde_server.cpp) and tests/sim/test_rtde_session.cpp drive the very same
// handler with a host of their own.
//
// The handler owns the per-client protocol state: the negotiated version, the
// output recipe, the input recipes, the started flag and the recipe ids handed
// out. Everything it produces goes through the host, in the order a controller
// produces it (a warning text message before the reply it explains, a START
// reply before streaming is switched on, a PAUSE's state change before its
// reply). It is used from one thread (the session's reader); the host's
// callbacks are where the server takes its locks.
//
// Requests the handler cannot decode throw ProtocolError (the stream cannot be
// trusted any further); whatever the host throws (a send failing) propagates.
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <vector>

#include "softpick/arm/rtde/protocol.hpp"
#include "softpick/sim/rtde_server.hpp"

namespace spdlog {
class logger;
}

namespace softpick::sim {

/// The `source` field of the text messages the simulated controller sends.
inline constexpr const char* kRtdeServerSource = "softpick-sim RTDE";

/// A text message as the simulated controller sends it: message and source clipped
/// to the 255 bytes of v2's uint8 length fields, in `protocol_version`'s layout.
std::vector<std::uint8_t> encode_server_text(arm::rtde::TextMessage message, int protocol_version);

/// An output recipe a client set up (what the streamer sends).
struct RtdeOutputRecipe {
  std::uint8_t id = 0;
  std::vector<std::string> names;
  std::vector<arm::rtde::RtdeType> types;
  double frequency_hz = 125.0;
};

/// An input recipe a client set up (what its data packages carry).
struct RtdeInputRecipe {
  std::vector<std::string> names;
  std::vector<arm::rtde::RtdeType> types;
};

/// What the handler needs outside itself. Callbacks run on the handler's thread,
/// inside RtdeSession::receive() / handle().
class RtdeSessionHost {
 public:
  virtual ~RtdeSessionHost() = default;
  /// A whole packet for the client (replies and text messages), in order.
  virtual void send(std::vector<std::uint8_t> packet) = 0;
  /// The values of one input data package, decoded against its recipe
  /// (values.size() == names.size(), each of the name's catalogue type).
  virtual void write_inputs(std::span<const std::string> names, std::span<const arm::rtde::RtdeValue> values) = 0;
  /// Input ownership across clients, checked and (when `claim`) taken in one step:
  /// returns, per name, whether another client owns it; when `claim` is true and
  /// no name is owned by another client, every name is now owned by this one.
  virtual std::vector<bool> claim_inputs(std::span<const std::string> names, bool claim) = 0;
  /// Fault injection: the refusal pending for the next setup request, consumed.
  virtual std::optional<RecipeRefusal> take_refusal() { return std::nullopt; }
  /// The protocol version the client negotiated (before the reply is sent).
  virtual void protocol_version_changed(int /*version*/) {}
  /// A new output recipe was accepted (before its reply is sent; never while started).
  virtual void output_recipe_changed(const RtdeOutputRecipe& /*recipe*/) {}
  /// START accepted (true; after its reply is sent) or PAUSE (false; before its
  /// reply). Called on every such request, also when the state does not change:
  /// the streamer restarts its schedule.
  virtual void streaming_changed(bool /*started*/) {}
};

struct RtdeSessionConfig {
  /// Highest protocol version accepted.
  std::uint16_t max_protocol_version = 2;
  arm::rtde::ControllerVersion controller_version{5, 15, 0, 0};
  /// Output frequency ceiling [Hz]; a faster request is clamped with a warning.
  double max_frequency_hz = 500.0;
  /// Output frequency of protocol-1 clients [Hz].
  double v1_frequency_hz = 125.0;
  /// The client, for log lines.
  std::string peer;
  /// Where warnings and client text messages are logged; nullptr = spdlog's default logger.
  std::shared_ptr<spdlog::logger> logger;
};

class RtdeSession {
 public:
  RtdeSession(RtdeSessionHost& host, RtdeSessionConfig config);

  /// Bytes as received: split into frames (arm::rtde::FrameSplitter), each handled
  /// in turn. A partial frame is kept for the next call.
  void receive(std::span<const std::uint8_t> bytes);
  /// One request.
  void handle(const arm::rtde::Frame& frame);

  /// A text message in the negotiated layout (encode_server_text).
  std::vector<std::uint8_t> text_packet(const arm::rtde::TextMessage& message) const;

  /// 1 until the client negotiates another version.
  int protocol_version() const noexcept { return version_; }
  bool started() const noexcept { return started_; }
  const std::optional<RtdeOutputRecipe>& output_recipe() const noexcept { return output_; }
  const std::map<std::uint8_t, RtdeInputRecipe>& input_recipes() const noexcept { return inputs_; }
  /// Recipe ids handed out so far (outputs and inputs share 1..255).
  int recipes_created() const noexcept { return recipes_created_; }

 private:
  void setup_outputs(const arm::rtde::Frame& f);
  void setup_inputs(const arm::rtde::Frame& f);
  void on_input(const arm::rtde::Frame& f);
  void start();
  void pause();
  void warn_client(const std::string& text);
  std::uint8_t allocate_recipe_id();

  RtdeSessionHost& host_;
  RtdeSessionConfig config_;
  std::shared_ptr<spdlog::logger> log_;
  arm::rtde::FrameSplitter splitter_;
  int version_ = 1;  // a client that never negotiates speaks v1
  bool started_ = false;
  std::optional<RtdeOutputRecipe> output_;
  std::map<std::uint8_t, RtdeInputRecipe> inputs_;
  int recipes_created_ = 0;
  std::set<std::uint8_t> warned_unknown_ids_;
};

}  // namespace softpick::sim
