// RTDE, client side: arbitrary bytes as the controller -> client stream, handled
// as arm/rtde/client.cpp handles it (FrameSplitter, then the decoder of each
// packet type; a setup reply sets up the recipe later data packages are decoded
// against). Checks, besides "no crash, only softpick::Error": every packet that
// decodes re-encodes to the same bytes (bool fields normalised to 0/1).
//
// Input layout: byte 0 bit 0 = protocol version (0 -> 1, 1 -> 2), bits 1..7 =
// where to cut the stream into two recv() chunks; the rest is the stream.
#include <algorithm>
#include <cstring>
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

// The payload with each BOOL field as 0/1, which is what re-encoding gives.
std::vector<std::uint8_t> normalised(const std::vector<std::uint8_t>& payload, std::span<const RtdeType> types,
                                     bool with_id) {
  std::vector<std::uint8_t> out = payload;
  std::size_t at = with_id ? 1 : 0;
  for (RtdeType t : types) {
    if (t == RtdeType::boolean) out[at] = out[at] != 0 ? 1 : 0;
    at += wire_size(t);
  }
  return out;
}

struct ClientState {
  int version = 2;
  std::uint8_t recipe_id = 1;
  // Until a setup reply arrives, a recipe with one field of every type.
  std::vector<RtdeType> types{RtdeType::float64, RtdeType::vector6d,      RtdeType::int32,
                              RtdeType::uint32,  RtdeType::uint64,        RtdeType::boolean,
                              RtdeType::uint8,   RtdeType::vector3d,      RtdeType::vector6int32,
                              RtdeType::vector6uint32};
};

void on_data(ClientState& s, const Frame& f) {
  const bool with_id = s.version >= 2;
  if (with_id && (f.payload.empty() || peek_recipe_id(f.payload) != s.recipe_id)) return;
  const DataPackage p = decode_data_package(f.payload, s.types, with_id);
  FUZZ_CHECK(p.values.size() == s.types.size());
  for (std::size_t i = 0; i < p.values.size(); ++i) {
    FUZZ_CHECK(type_of(p.values[i]) == s.types[i]);
    (void)to_string(p.values[i]);
  }
  auto again = encode(p, with_id);
  auto expected = packet_of(f);
  const auto norm = normalised(f.payload, s.types, with_id);
  std::copy(norm.begin(), norm.end(), expected.begin() + kHeaderSize);
  FUZZ_CHECK(again == expected);
}

void on_text(ClientState& s, const Frame& f) {
  // As the client: the negotiated layout first, then the other one.
  for (int v : {s.version, 3 - s.version}) {
    try {
      const TextMessage m = decode_text_message(f.payload, v);
      (void)level_name(m.level);
      FUZZ_CHECK(encode(m, v) == packet_of(f));
      return;
    } catch (const softpick::ProtocolError&) {
    }
  }
}

void on_setup_reply(ClientState& s, const Frame& f, PacketType type) {
  const bool with_id = type == PacketType::setup_inputs || s.version >= 2;
  const SetupReply r = decode_setup_reply(f.payload, type, with_id);
  FUZZ_CHECK(encode(r, type, with_id) == packet_of(f));
  std::vector<RtdeType> types;
  for (const auto& token : r.types) {
    const auto t = parse_type_name(token);
    if (!t) return;  // the client's checked_recipe_types refuses the recipe
    FUZZ_CHECK(type_name(*t) == token);
    types.push_back(*t);
  }
  if (r.recipe_id == 0 || type != PacketType::setup_outputs) return;
  s.recipe_id = r.recipe_id;
  s.types = std::move(types);
}

void handle(ClientState& s, const Frame& f) {
  fz::guard([&] {
    switch (static_cast<PacketType>(f.type)) {
      case PacketType::request_protocol_version: {
        const auto r = decode_request_protocol_version_reply(f.payload);
        FUZZ_CHECK(encode(r).size() == kHeaderSize + 1);
        return;
      }
      case PacketType::get_urcontrol_version: {
        const auto v = decode_controller_version(f.payload);
        (void)to_string(v);
        FUZZ_CHECK(encode(v) == packet_of(f));
        return;
      }
      case PacketType::text_message: on_text(s, f); return;
      case PacketType::setup_outputs: on_setup_reply(s, f, PacketType::setup_outputs); return;
      case PacketType::setup_inputs: on_setup_reply(s, f, PacketType::setup_inputs); return;
      case PacketType::start:
      case PacketType::pause: (void)decode_accepted(f.payload, static_cast<PacketType>(f.type)); return;
      case PacketType::data_package: on_data(s, f); return;
    }
    (void)packet_type_name(f.type);
  });
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  ClientState s;
  s.version = (data[0] & 1) ? 2 : 1;
  const std::span<const std::uint8_t> stream(data + 1, size - 1);
  const std::size_t cut = std::min<std::size_t>(stream.size(), static_cast<std::size_t>(data[0] >> 1));

  FrameSplitter splitter;
  std::size_t frames = 0;
  fz::guard([&] {
    splitter.feed(stream.first(cut));
    while (auto f = splitter.next()) handle(s, *f), ++frames;
    splitter.feed(stream.subspan(cut));
    while (auto f = splitter.next()) handle(s, *f), ++frames;
  });
  FUZZ_CHECK(splitter.buffered() <= stream.size());
  (void)frames;
  return 0;
}
