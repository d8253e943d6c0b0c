// RTDE, simulated controller side: arbitrary bytes as the client -> controller
// stream, handled by the simulated controller's own request handling
// (sim::RtdeSession, src/sim/rtde_session.cpp: the class sim/rtde_server.cpp's
// sessions run, here without sockets). The bytes are fed frame by frame as the
// server's FrameSplitter sees them (each frame in two pieces, so reassembly is
// exercised), and the host of the handler records what it sends and writes.
// Checks:
//   - only softpick::Error escapes; the handler throws ProtocolError exactly when
//     the request does not decode (the server then ends the session with an
//     EXCEPTION text message, which must itself encode);
//   - each decoded request re-encodes to the same bytes;
//   - every packet sent is well framed and decodes as the client would decode it,
//     text messages in the negotiated layout;
//   - the replies agree with the request and the handler's state: version
//     negotiation, one setup token per name (the catalogue type, NOT_FOUND or, for
//     inputs another client owns, IN_USE), a recipe id only for a recipe whose
//     every name was found, never a new output recipe while started, START
//     accepted exactly when a recipe is set up and answered before streaming is
//     switched on, PAUSE switching it off before its reply, input data packages
//     written only for a recipe set up, with the recipe's types, and an unknown
//     recipe id warned about once.
#include <cmath>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <vector>

#include <spdlog/logger.h>

#include "fuzz_support.hpp"
#include "sim/rtde_session.hpp"
#include "softpick/arm/rtde/protocol.hpp"
#include "softpick/arm/rtde/variables.hpp"

using namespace softpick::arm::rtde;
namespace fz = softpick::fuzz;
namespace sim = softpick::sim;
using Bytes = std::vector<std::uint8_t>;

namespace {

// Owned by another client throughout: setting it up must answer IN_USE.
const std::string kOwnedByOther = "input_bit_registers0_to_31";

struct Host final : sim::RtdeSessionHost {
  enum class Event { send, write, version, output, streaming_on, streaming_off };
  std::vector<Event> events;
  std::vector<Bytes> sent;
  std::vector<std::vector<std::string>> write_names;
  std::vector<std::vector<RtdeValue>> write_values;
  std::set<std::string> mine;

  void send(Bytes p) override {
    events.push_back(Event::send);
    sent.push_back(std::move(p));
  }
  void write_inputs(std::span<const std::string> names, std::span<const RtdeValue> values) override {
    events.push_back(Event::write);
    write_names.emplace_back(names.begin(), names.end());
    write_values.emplace_back(values.begin(), values.end());
  }
  std::vector<bool> claim_inputs(std::span<const std::string> names, bool claim) override {
    std::vector<bool> in_use;
    bool any = false;
    for (const auto& n : names) {
      in_use.push_back(n == kOwnedByOther);
      any = any || in_use.back();
    }
    if (claim && !any) mine.insert(names.begin(), names.end());
    return in_use;
  }
  void protocol_version_changed(int) override { events.push_back(Event::version); }
  void output_recipe_changed(const sim::RtdeOutputRecipe&) override { events.push_back(Event::output); }
  void streaming_changed(bool on) override { events.push_back(on ? Event::streaming_on : Event::streaming_off); }

  void clear() {
    events.clear();
    sent.clear();
    write_names.clear();
    write_values.clear();
  }
};

sim::RtdeSessionConfig quiet_config() {
  sim::RtdeSessionConfig c;
  c.peer = "fuzz";
  static const auto sinkless = std::make_shared<spdlog::logger>("fuzz_rtde_server");
  c.logger = sinkless;
  return c;
}

std::span<const std::uint8_t> payload_of(const Bytes& p) { return std::span(p).subspan(kHeaderSize); }

// Every packet the handler sends: framed as the size field says, within it.
void check_framing(const Bytes& p) {
  FUZZ_CHECK(p.size() >= kHeaderSize && p.size() <= kMaxPacketSize);
  FUZZ_CHECK(((std::size_t{p[0]} << 8) | p[1]) == p.size());
}

// A text message the handler sent: decodes in the negotiated layout, names the server.
void check_text(const Bytes& p, int version, MessageLevel level) {
  FUZZ_CHECK(p[2] == static_cast<std::uint8_t>(PacketType::text_message));
  const auto m = decode_text_message(payload_of(p), version);
  FUZZ_CHECK(m.level == level);
  if (version >= 2) FUZZ_CHECK(m.source == sim::kRtdeServerSource);
}

// All but the last sent packet are warnings; the last is the reply of type `t`.
const Bytes& reply_after_warnings(const Host& h, int version, PacketType t) {
  FUZZ_CHECK(!h.sent.empty());
  for (std::size_t i = 0; i + 1 < h.sent.size(); ++i) check_text(h.sent[i], version, MessageLevel::warning);
  FUZZ_CHECK(h.sent.back()[2] == static_cast<std::uint8_t>(t));
  return h.sent.back();
}

std::size_t index_of(const Host& h, Host::Event e) {
  for (std::size_t i = 0; i < h.events.size(); ++i)
    if (h.events[i] == e) return i;
  return h.events.size();
}

struct Before {
  int version;
  bool started;
  std::optional<sim::RtdeOutputRecipe> output;
  std::size_t inputs;
  int recipes_created;
};

class Driver {
 public:
  Driver() : session_(host_, quiet_config()) {}

  // Returns false once the session is over (the handler threw).
  bool frame(std::span<const std::uint8_t> raw) {
    const std::uint8_t type = raw[2];
    const auto payload = raw.subspan(kHeaderSize);
    const Before b{session_.protocol_version(), session_.started(), session_.output_recipe(),
                   session_.input_recipes().size(), session_.recipes_created()};
    const bool decodes = check_request(type, payload, raw, b.version);
    host_.clear();
    // The frame in two pieces: nothing may happen before it is complete.
    const std::size_t cut = raw.size() / 2;
    bool threw = false;
    try {
      session_.receive(raw.first(cut));
      FUZZ_CHECK(host_.events.empty());
      session_.receive(raw.subspan(cut));
    } catch (const softpick::ProtocolError& e) {
      threw = true;
      FUZZ_CHECK(!decodes);
      check_text(session_.text_packet({e.what(), sim::kRtdeServerSource, MessageLevel::exception}),
                 session_.protocol_version(), MessageLevel::exception);
    }
    if (!threw) FUZZ_CHECK(decodes);
    for (const auto& p : host_.sent) check_framing(p);
    if (threw) return false;
    check_replies(type, payload, b);
    return true;
  }

  // What is left after the last whole frame: a partial frame is kept, not handled;
  // a header whose size is below 3 ends the stream with ProtocolError.
  void tail(std::span<const std::uint8_t> rest, bool bad_header) {
    host_.clear();
    bool threw = false;
    try {
      session_.receive(rest);
    } catch (const softpick::ProtocolError&) {
      threw = true;
    }
    FUZZ_CHECK(threw == bad_header);
    FUZZ_CHECK(host_.events.empty());
  }

 private:
  // Decodes the request as the handler will (with the state before it); false
  // when the handler must reject it. A request that decodes re-encodes to its bytes.
  bool check_request(std::uint8_t type, std::span<const std::uint8_t> payload, std::span<const std::uint8_t> raw,
                     int version) {
    const Bytes packet(raw.begin(), raw.end());
    try {
      switch (static_cast<PacketType>(type)) {
        case PacketType::request_protocol_version:
          FUZZ_CHECK(encode(decode_request_protocol_version(payload)) == packet);
          return true;
        case PacketType::setup_outputs:
          FUZZ_CHECK(encode(decode_setup_outputs_request(payload, version), version) == packet);
          return true;
        case PacketType::setup_inputs:
          FUZZ_CHECK(encode(decode_setup_inputs_request(payload)) == packet);
          return true;
        case PacketType::text_message:
          (void)level_name(decode_text_message(payload, version).level);
          FUZZ_CHECK(encode(decode_text_message(payload, version), version) == packet);
          return true;
        case PacketType::data_package: {
          const auto it = session_.input_recipes().find(peek_recipe_id(payload));
          if (it != session_.input_recipes().end()) (void)decode_data_package(payload, it->second.types, true);
          return true;
        }
        case PacketType::get_urcontrol_version:
        case PacketType::start:
        case PacketType::pause: return true;
      }
      (void)packet_type_name(type);
      return true;
    } catch (const softpick::ProtocolError&) {
      return false;
    }
  }

  void check_replies(std::uint8_t type, std::span<const std::uint8_t> payload, const Before& b) {
    const int v = session_.protocol_version();
    switch (static_cast<PacketType>(type)) {
      case PacketType::request_protocol_version: {
        const auto req = decode_request_protocol_version(payload);
        const bool ok = req.version >= 1 && req.version <= 2;
        FUZZ_CHECK(host_.sent.size() == 1 && host_.sent[0] == encode(RequestProtocolVersionReply{ok}));
        FUZZ_CHECK(decode_request_protocol_version_reply(payload_of(host_.sent[0])).accepted == ok);
        FUZZ_CHECK(v == (ok ? req.version : b.version));
        if (ok) FUZZ_CHECK(index_of(host_, Host::Event::version) < index_of(host_, Host::Event::send));
        return;
      }
      case PacketType::get_urcontrol_version:
        FUZZ_CHECK(host_.sent.size() == 1);
        FUZZ_CHECK(decode_controller_version(payload_of(host_.sent[0])) == (ControllerVersion{5, 15, 0, 0}));
        return;
      case PacketType::setup_outputs: check_setup_outputs(payload, b); return;
      case PacketType::setup_inputs: check_setup_inputs(payload, b); return;
      case PacketType::start: {
        const bool ok = b.output.has_value() || b.inputs > 0;
        const auto& r = reply_after_warnings(host_, v, PacketType::start);
        FUZZ_CHECK(host_.sent.size() == (ok ? 1U : 2U));
        FUZZ_CHECK(decode_accepted(payload_of(r), PacketType::start) == ok);
        FUZZ_CHECK(session_.started() == ok);
        if (ok) FUZZ_CHECK(host_.events.back() == Host::Event::streaming_on);  // after the reply
        else FUZZ_CHECK(index_of(host_, Host::Event::streaming_on) == host_.events.size());
        return;
      }
      case PacketType::pause:
        FUZZ_CHECK(host_.sent.size() == 1);
        FUZZ_CHECK(decode_accepted(payload_of(host_.sent[0]), PacketType::pause));
        FUZZ_CHECK(!session_.started());
        FUZZ_CHECK(host_.events.size() == 2 && host_.events[0] == Host::Event::streaming_off);
        return;
      case PacketType::data_package: check_input(payload); return;
      case PacketType::text_message: FUZZ_CHECK(host_.events.empty()); return;
    }
    FUZZ_CHECK(host_.events.empty());  // unknown packet types are ignored
    FUZZ_CHECK(session_.started() == b.started && session_.recipes_created() == b.recipes_created);
  }

  void check_setup_outputs(std::span<const std::uint8_t> payload, const Before& b) {
    const int v = b.version;
    const auto req = decode_setup_outputs_request(payload, v);
    const auto& r = reply_after_warnings(host_, v, PacketType::setup_outputs);
    const auto reply = decode_setup_reply(payload_of(r), PacketType::setup_outputs, v >= 2);
    FUZZ_CHECK(reply.types.size() == req.names.size());
    bool all_found = !req.names.empty();
    for (std::size_t i = 0; i < req.names.size(); ++i) {
      const auto t = output_type(req.names[i]);
      FUZZ_CHECK(t ? reply.types[i] == type_name(*t) : reply.types[i] == kNotFound);
      all_found = all_found && t.has_value();
    }
    const bool accepted = session_.recipes_created() > b.recipes_created;
    FUZZ_CHECK(session_.recipes_created() <= b.recipes_created + 1);
    if (v >= 2) FUZZ_CHECK(reply.recipe_id == (accepted ? session_.recipes_created() : 0));
    if (accepted) {
      FUZZ_CHECK(all_found && !b.started);
      const auto& out = *session_.output_recipe();
      FUZZ_CHECK(out.id == session_.recipes_created() && out.names == req.names);
      FUZZ_CHECK(out.types.size() == out.names.size());
      FUZZ_CHECK(std::isfinite(out.frequency_hz) && out.frequency_hz > 0.0 && out.frequency_hz <= 500.0);
      FUZZ_CHECK(index_of(host_, Host::Event::output) < host_.events.size() - 1);  // before the reply
    } else {
      FUZZ_CHECK(index_of(host_, Host::Event::output) == host_.events.size());
      FUZZ_CHECK((session_.output_recipe().has_value() == b.output.has_value()));
      if (b.output) FUZZ_CHECK(session_.output_recipe()->id == b.output->id);
    }
  }

  void check_setup_inputs(std::span<const std::uint8_t> payload, const Before& b) {
    const auto req = decode_setup_inputs_request(payload);
    FUZZ_CHECK(host_.sent.size() == 1);
    const auto reply = decode_setup_reply(payload_of(host_.sent[0]), PacketType::setup_inputs, true);
    FUZZ_CHECK(reply.types.size() == req.names.size());
    bool all_types = !req.names.empty();
    for (std::size_t i = 0; i < req.names.size(); ++i) {
      const auto t = input_type(req.names[i]);
      if (!t) FUZZ_CHECK(reply.types[i] == kNotFound);
      else if (req.names[i] == kOwnedByOther) FUZZ_CHECK(reply.types[i] == kInUse);
      else FUZZ_CHECK(reply.types[i] == type_name(*t));
      all_types = all_types && t && req.names[i] != kOwnedByOther;
    }
    FUZZ_CHECK(host_.mine.count(kOwnedByOther) == 0);
    if (reply.recipe_id != 0) {
      FUZZ_CHECK(all_types && reply.recipe_id == session_.recipes_created());
      FUZZ_CHECK(session_.input_recipes().size() == b.inputs + 1);
      const auto& recipe = session_.input_recipes().at(reply.recipe_id);
      FUZZ_CHECK(recipe.names == req.names && recipe.types.size() == req.names.size());
      for (const auto& n : req.names) FUZZ_CHECK(host_.mine.count(n) == 1);
    } else {
      FUZZ_CHECK(!all_types || b.recipes_created >= 255);
      FUZZ_CHECK(session_.input_recipes().size() == b.inputs);
    }
  }

  void check_input(std::span<const std::uint8_t> payload) {
    const std::uint8_t id = peek_recipe_id(payload);
    const auto it = session_.input_recipes().find(id);
    FUZZ_CHECK(host_.sent.size() <= 1);
    if (it == session_.input_recipes().end()) {
      FUZZ_CHECK(host_.write_values.empty());
      const bool first = warned_.insert(id).second;
      FUZZ_CHECK(host_.sent.size() == (first ? 1U : 0U));
      if (first) check_text(host_.sent[0], session_.protocol_version(), MessageLevel::warning);
      return;
    }
    FUZZ_CHECK(host_.sent.empty() && host_.write_values.size() == 1);
    const auto& recipe = it->second;
    FUZZ_CHECK(host_.write_names[0] == recipe.names);
    FUZZ_CHECK(host_.write_values[0].size() == recipe.names.size());
    for (std::size_t i = 0; i < recipe.names.size(); ++i) {
      FUZZ_CHECK(type_of(host_.write_values[0][i]) == recipe.types[i]);
      FUZZ_CHECK(input_type(recipe.names[i]) == recipe.types[i]);
      (void)to_string(host_.write_values[0][i]);
    }
  }

  Host host_;
  sim::RtdeSession session_;
  std::set<std::uint8_t> warned_;  // unknown input recipe ids warned about
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  fz::guard([&] {
    Driver d;
    const std::span<const std::uint8_t> bytes(data, size);
    std::size_t at = 0;
    // Frame by frame as the server's FrameSplitter splits the stream.
    while (bytes.size() - at >= kHeaderSize) {
      const std::size_t n = (std::size_t{bytes[at]} << 8) | bytes[at + 1];
      if (n < kHeaderSize) return d.tail(bytes.subspan(at), true);
      if (bytes.size() - at < n) break;
      if (!d.frame(bytes.subspan(at, n))) return;
      at += n;
    }
    if (at < bytes.size()) d.tail(bytes.subspan(at), false);
  });
  return 0;
}
