#include "sim/rtde_session.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "softpick/arm/rtde/variables.hpp"

namespace softpick::sim {

using namespace arm::rtde;  // NOLINT: this file is the RTDE server's request handling

std::vector<std::uint8_t> encode_server_text(TextMessage m, int protocol_version) {
  // v2 text fields are length-prefixed with a uint8.
  if (m.message.size() > 255) m.message.resize(255);
  if (m.source.size() > 255) m.source.resize(255);
  return encode(m, protocol_version);
}

RtdeSession::RtdeSession(RtdeSessionHost& host, RtdeSessionConfig config)
    : host_(host), config_(std::move(config)), log_(config_.logger ? config_.logger : spdlog::default_logger()) {}

void RtdeSession::receive(std::span<const std::uint8_t> bytes) {
  splitter_.feed(bytes);
  while (auto frame = splitter_.next()) handle(*frame);
}

std::vector<std::uint8_t> RtdeSession::text_packet(const TextMessage& message) const {
  return encode_server_text(message, version_);
}

void RtdeSession::warn_client(const std::string& text) {
  log_->warn("RTDE server → {}: {}", config_.peer, text);
  host_.send(text_packet({text, kRtdeServerSource, MessageLevel::warning}));
}

std::uint8_t RtdeSession::allocate_recipe_id() {
  // Ids 1..255 per client; 0 is the protocol's "failed".
  if (recipes_created_ >= 255) return 0;
  return static_cast<std::uint8_t>(++recipes_created_);
}

void RtdeSession::handle(const Frame& f) {
  switch (static_cast<PacketType>(f.type)) {
    case PacketType::request_protocol_version: {
      const auto req = decode_request_protocol_version(f.payload);
      const bool ok = req.version >= 1 && req.version <= config_.max_protocol_version;
      if (ok) {
        version_ = req.version;
        host_.protocol_version_changed(version_);
      }
      host_.send(encode(RequestProtocolVersionReply{ok}));
      return;
    }
    case PacketType::get_urcontrol_version: host_.send(encode(config_.controller_version)); return;
    case PacketType::setup_outputs: setup_outputs(f); return;
    case PacketType::setup_inputs: setup_inputs(f); return;
    case PacketType::start: start(); return;
    case PacketType::pause: pause(); return;
    case PacketType::data_package: on_input(f); return;
    case PacketType::text_message: {
      const auto m = decode_text_message(f.payload, version_);
      log_->info("RTDE client {} [{}] {}: {}", config_.peer, m.source, level_name(m.level), m.message);
      return;
    }
  }
  log_->warn("RTDE server: {} sent {} ({} bytes), ignored", config_.peer, packet_type_name(f.type),
             f.payload.size());
}

void RtdeSession::start() {
  const bool ok = output_.has_value() || !inputs_.empty();
  if (!ok) warn_client("START refused: no output or input recipe is set up");
  // The reply goes out before the first data package, as a controller sends it:
  // the streamer starts only after it.
  host_.send(encode(StartReply{ok}));
  if (ok) {
    started_ = true;
    host_.streaming_changed(true);
  }
}

void RtdeSession::pause() {
  started_ = false;
  host_.streaming_changed(false);
  host_.send(encode(PauseReply{true}));
}

void RtdeSession::setup_outputs(const Frame& f) {
  const int version = version_;
  const auto req = decode_setup_outputs_request(f.payload, version);
  SetupReply reply;
  std::vector<RtdeType> types;
  bool ok = !req.names.empty();
  for (const auto& name : req.names) {
    if (auto t = output_type(name)) {
      reply.types.emplace_back(type_name(*t));
      types.push_back(*t);
    } else {
      reply.types.emplace_back(kNotFound);
      ok = false;
    }
  }
  double frequency_hz = version >= 2 ? req.frequency_hz : config_.v1_frequency_hz;
  if (!std::isfinite(frequency_hz) || frequency_hz <= 0.0) {
    warn_client(fmt::format("output frequency {} Hz is not positive: setup refused", frequency_hz));
    ok = false;
  } else if (frequency_hz > config_.max_frequency_hz) {
    warn_client(fmt::format("output frequency {} Hz is above the {} Hz maximum: clamped", frequency_hz,
                            config_.max_frequency_hz));
    frequency_hz = config_.max_frequency_hz;
  }
  if (auto refusal = host_.take_refusal()) {
    ok = false;
    if (*refusal == RecipeRefusal::not_found) std::fill(reply.types.begin(), reply.types.end(), kNotFound);
  }
  if (ok && started_) {
    ok = false;
    warn_client("output setup refused while synchronisation is running: pause first");
  }
  reply.recipe_id = ok ? allocate_recipe_id() : 0;
  if (reply.recipe_id != 0) {
    output_ = RtdeOutputRecipe{reply.recipe_id, req.names, std::move(types), frequency_hz};
    host_.output_recipe_changed(*output_);
  }
  host_.send(encode(reply, PacketType::setup_outputs, version >= 2));
}

void RtdeSession::setup_inputs(const Frame& f) {
  const auto req = decode_setup_inputs_request(f.payload);
  const auto refusal = host_.take_refusal();
  const bool refuse_names = refusal && *refusal == RecipeRefusal::not_found;
  std::vector<std::optional<RtdeType>> catalogue;
  catalogue.reserve(req.names.size());
  // Everything but the ownership is known before asking the host, which checks
  // and claims the names in one step (another client may be setting up too).
  bool claimable = !req.names.empty() && !refusal && recipes_created_ < 255;
  for (const auto& name : req.names) {
    catalogue.push_back(input_type(name));
    if (!catalogue.back()) claimable = false;
  }
  const std::vector<bool> in_use = host_.claim_inputs(req.names, claimable);
  SetupReply reply;
  std::vector<RtdeType> types;
  bool ok = !req.names.empty() && !refusal;
  for (std::size_t i = 0; i < req.names.size(); ++i) {
    if (!catalogue[i] || refuse_names) {
      reply.types.emplace_back(kNotFound);
      ok = false;
    } else if (i < in_use.size() && in_use[i]) {
      reply.types.emplace_back(kInUse);
      ok = false;
    } else {
      reply.types.emplace_back(type_name(*catalogue[i]));
      types.push_back(*catalogue[i]);
    }
  }
  // `ok` implies `claimable`, so the names are this client's now and an id is left.
  if (ok) {
    reply.recipe_id = allocate_recipe_id();
    if (reply.recipe_id != 0) inputs_[reply.recipe_id] = RtdeInputRecipe{req.names, std::move(types)};
  }
  host_.send(encode(reply, PacketType::setup_inputs, true));
}

void RtdeSession::on_input(const Frame& f) {
  const std::uint8_t recipe_id = peek_recipe_id(f.payload);
  const auto it = inputs_.find(recipe_id);
  if (it == inputs_.end()) {
    // Once per id: a client streaming at 500 Hz would otherwise flood its own link.
    if (warned_unknown_ids_.insert(recipe_id).second)
      warn_client(fmt::format("data package for unknown input recipe {} ignored", recipe_id));
    return;
  }
  const RtdeInputRecipe& recipe = it->second;
  const DataPackage pkg = decode_data_package(f.payload, recipe.types, true);
  host_.write_inputs(recipe.names, pkg.values);
}

}  // namespace softpick::sim
