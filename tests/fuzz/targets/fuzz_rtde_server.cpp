// RTDE, simulated controller side: arbitrary bytes as the client -> controller
// stream, handled as sim/rtde_server.cpp's session does (FrameSplitter; protocol
// version negotiation; SETUP_OUTPUTS / SETUP_INPUTS validated against the
// catalogue of arm/rtde/variables.cpp; input data packages decoded against the
// recipes set up; text messages in the negotiated layout), and every reply the
// server would send is encoded. The session itself is private to the server and
// needs sockets, so this drives the same public decoders in the same order.
// Checks: only softpick::Error escapes; each decoded request re-encodes to the
// same bytes; replies always encode (a reply longer than the 16-bit size field
// is a ProtocolError, as the server reports it).
#include <cmath>
#include <map>
#include <set>
#include <span>
#include <vector>

#include "fuzz_support.hpp"
#include "softpick/arm/rtde/protocol.hpp"
#include "softpick/arm/rtde/variables.hpp"

using namespace softpick::arm::rtde;
namespace fz = softpick::fuzz;

namespace {

std::vector<std::uint8_t> packet_of(const Frame& f) {
  std::vector<std::uint8_t> out;
  const std::size_t size = f.payload.size() + kHeaderSize;
  out.push_back(static_cast<std::uint8_t>(size >> 8));
  out.push_back(static_cast<std::uint8_t>(size));
  out.push_back(f.type);
  out.insert(out.end(), f.payload.begin(), f.payload.end());
  return out;
}

struct Session {
  int version = 1;  // a client that never negotiates speaks v1 (as the server)
  int recipes_created = 0;
  bool started = false;
  bool have_output = false;
  std::map<std::uint8_t, std::vector<RtdeType>> inputs;
  std::map<std::string, int> input_owner;  // all owned by this client
};

std::uint8_t allocate(Session& s) {
  if (s.recipes_created >= 255) return 0;
  return static_cast<std::uint8_t>(++s.recipes_created);
}

void setup_outputs(Session& s, const Frame& f) {
  const auto req = decode_setup_outputs_request(f.payload, s.version);
  FUZZ_CHECK(encode(req, s.version) == packet_of(f));
  SetupReply reply;
  bool ok = !req.names.empty();
  for (const auto& name : req.names) {
    if (auto t = output_type(name)) {
      reply.types.emplace_back(type_name(*t));
    } else {
      reply.types.emplace_back(kNotFound);
      ok = false;
    }
  }
  const double hz = s.version >= 2 ? req.frequency_hz : 125.0;
  if (!std::isfinite(hz) || hz <= 0.0) ok = false;
  if (ok && s.started) ok = false;
  reply.recipe_id = ok ? allocate(s) : 0;
  if (reply.recipe_id) s.have_output = true;
  const auto out = encode(reply, PacketType::setup_outputs, s.version >= 2);
  FUZZ_CHECK(decode_setup_reply(std::span(out).subspan(kHeaderSize), PacketType::setup_outputs, s.version >= 2)
                 .types == reply.types);
}

void setup_inputs(Session& s, const Frame& f) {
  const auto req = decode_setup_inputs_request(f.payload);
  FUZZ_CHECK(encode(req) == packet_of(f));
  SetupReply reply;
  std::vector<RtdeType> types;
  bool ok = !req.names.empty();
  for (const auto& name : req.names) {
    if (const auto t = input_type(name)) {
      reply.types.emplace_back(type_name(*t));
      types.push_back(*t);
    } else {
      reply.types.emplace_back(kNotFound);
      ok = false;
    }
  }
  if (ok) {
    reply.recipe_id = allocate(s);
    if (reply.recipe_id) {
      for (const auto& name : req.names) s.input_owner[name] = 1;
      s.inputs[reply.recipe_id] = types;
    }
  }
  (void)encode(reply, PacketType::setup_inputs, true);
}

void on_input(Session& s, const Frame& f) {
  const std::uint8_t id = peek_recipe_id(f.payload);
  const auto it = s.inputs.find(id);
  if (it == s.inputs.end()) return;
  const DataPackage pkg = decode_data_package(f.payload, it->second, true);
  FUZZ_CHECK(pkg.recipe_id == id && pkg.values.size() == it->second.size());
  for (const auto& v : pkg.values) (void)to_string(v);
}

void handle(Session& s, const Frame& f) {
  switch (static_cast<PacketType>(f.type)) {
    case PacketType::request_protocol_version: {
      const auto req = decode_request_protocol_version(f.payload);
      FUZZ_CHECK(encode(req) == packet_of(f));
      const bool ok = req.version >= 1 && req.version <= 2;
      if (ok) s.version = req.version;
      (void)encode(RequestProtocolVersionReply{ok});
      return;
    }
    case PacketType::get_urcontrol_version: (void)encode(ControllerVersion{5, 15, 0, 0}); return;
    case PacketType::setup_outputs: setup_outputs(s, f); return;
    case PacketType::setup_inputs: setup_inputs(s, f); return;
    case PacketType::start:
      s.started = s.have_output || !s.inputs.empty();
      (void)encode(StartReply{s.started});
      return;
    case PacketType::pause:
      s.started = false;
      (void)encode(PauseReply{true});
      return;
    case PacketType::data_package: on_input(s, f); return;
    case PacketType::text_message: {
      const auto m = decode_text_message(f.payload, s.version);
      (void)level_name(m.level);
      FUZZ_CHECK(encode(m, s.version) == packet_of(f));
      return;
    }
  }
  (void)packet_type_name(f.type);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Session s;
  FrameSplitter splitter;
  // As the server: the first ProtocolError ends the session (it answers with an
  // EXCEPTION text message, which must itself encode).
  fz::guard([&] {
    try {
      splitter.feed(std::span(data, size));
      while (auto f = splitter.next()) handle(s, *f);
    } catch (const softpick::ProtocolError& e) {
      TextMessage m{e.what(), "softpick-sim", MessageLevel::exception};
      if (m.message.size() > 255) m.message.resize(255);
      (void)encode(m, s.version);
    }
  });
  return 0;
}
