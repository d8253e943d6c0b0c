// The simulated controller's RTDE request handling (sim/rtde_session.hpp) without
// sockets: requests in, the replies, register writes and state changes it hands
// its host out, in order. The server (sim/rtde_server.cpp) runs the same handler
// per client; tests/sim/test_rtde_client_server.cpp covers it end to end.
#include <gtest/gtest.h>

#include <cstdint>
#include <set>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <spdlog/logger.h>

#include "sim/rtde_session.hpp"
#include "softpick/arm/rtde/protocol.hpp"
#include "softpick/core/errors.hpp"

namespace softpick::sim {
namespace {
using namespace arm::rtde;
using Bytes = std::vector<std::uint8_t>;

Bytes packet(char type, const Bytes& payload = {}) {
  const std::size_t size = payload.size() + kHeaderSize;
  Bytes out;
  out.reserve(size);
  out.push_back(static_cast<std::uint8_t>(size >> 8));
  out.push_back(static_cast<std::uint8_t>(size));
  out.push_back(static_cast<std::uint8_t>(type));
  for (const std::uint8_t b : payload) out.push_back(b);
  return out;
}

Bytes ascii(std::string_view s) { return Bytes(s.begin(), s.end()); }

std::span<const std::uint8_t> payload_of(const Bytes& p) { return std::span(p).subspan(kHeaderSize); }

// Records everything the handler hands out; `others` are inputs another client owns.
class RecordingHost : public RtdeSessionHost {
 public:
  std::vector<Bytes> sent;
  std::vector<std::string> events;  // "send V", "version 2", "output 1", "streaming 1", "write 2", "claim 0/1"
  std::vector<std::vector<RtdeValue>> writes;
  std::set<std::string> others;
  std::set<std::string> mine;
  std::optional<RecipeRefusal> refusal;

  void send(Bytes p) override {
    events.push_back(std::string("send ") + static_cast<char>(p.at(2)));
    sent.push_back(std::move(p));
  }
  void write_inputs(std::span<const std::string> names, std::span<const RtdeValue> values) override {
    EXPECT_EQ(names.size(), values.size());
    events.push_back("write " + std::to_string(values.size()));
    writes.emplace_back(values.begin(), values.end());
  }
  std::vector<bool> claim_inputs(std::span<const std::string> names, bool claim) override {
    events.push_back(std::string("claim ") + (claim ? "1" : "0"));
    std::vector<bool> in_use;
    bool any = false;
    for (const auto& n : names) {
      in_use.push_back(others.count(n) > 0);
      any = any || in_use.back();
    }
    if (claim && !any) mine.insert(names.begin(), names.end());
    return in_use;
  }
  std::optional<RecipeRefusal> take_refusal() override { return std::exchange(refusal, std::nullopt); }
  void protocol_version_changed(int v) override { events.push_back("version " + std::to_string(v)); }
  void output_recipe_changed(const RtdeOutputRecipe& r) override { events.push_back("output " + std::to_string(r.id)); }
  void streaming_changed(bool on) override { events.push_back(std::string("streaming ") + (on ? "1" : "0")); }
};

class RtdeSessionTest : public ::testing::Test {
 protected:
  RtdeSessionConfig quiet() {
    RtdeSessionConfig c;
    c.peer = "test-client";
    c.logger = std::make_shared<spdlog::logger>("rtde-session-test");  // no sinks
    return c;
  }
  RecordingHost host;
  RtdeSession session{host, quiet()};

  void negotiate_v2() {
    session.receive(packet('V', {0x00, 0x02}));
    host.sent.clear();
    host.events.clear();
  }
};

TEST_F(RtdeSessionTest, NegotiatesVersion2AndRefusesVersion3) {
  EXPECT_EQ(session.protocol_version(), 1);
  session.receive(packet('V', {0x00, 0x02}));
  ASSERT_EQ(host.sent.size(), 1U);
  EXPECT_EQ(host.sent[0], (Bytes{0x00, 0x04, 'V', 0x01}));
  EXPECT_EQ(session.protocol_version(), 2);
  EXPECT_EQ(host.events, (std::vector<std::string>{"version 2", "send V"}));

  session.receive(packet('V', {0x00, 0x03}));
  ASSERT_EQ(host.sent.size(), 2U);
  EXPECT_EQ(host.sent[1], (Bytes{0x00, 0x04, 'V', 0x00}));
  EXPECT_EQ(session.protocol_version(), 2);  // unchanged

  session.receive(packet('v'));
  ASSERT_EQ(host.sent.size(), 3U);
  EXPECT_EQ(decode_controller_version(payload_of(host.sent[2])), (ControllerVersion{5, 15, 0, 0}));
}

TEST_F(RtdeSessionTest, RequestsSplitAcrossReceivesAreReassembled) {
  const Bytes v = packet('V', {0x00, 0x02});
  session.receive(std::span(v).first(2));
  EXPECT_TRUE(host.sent.empty());
  session.receive(std::span(v).subspan(2));
  ASSERT_EQ(host.sent.size(), 1U);
  EXPECT_EQ(session.protocol_version(), 2);
}

TEST_F(RtdeSessionTest, UnknownOutputNameIsNotFoundWithRecipeId0) {
  negotiate_v2();
  Bytes req = encode(SetupOutputsRequest{125.0, {"timestamp", "no_such_output"}}, 2);
  session.receive(req);
  ASSERT_EQ(host.sent.size(), 1U);
  // v2 reply: recipe id 0, then the tokens.
  Bytes expected{0x00};  // recipe id 0
  for (const char c : std::string_view("DOUBLE,NOT_FOUND")) expected.push_back(static_cast<std::uint8_t>(c));
  EXPECT_EQ(host.sent[0], packet('O', expected));
  const auto reply = decode_setup_reply(payload_of(host.sent[0]), PacketType::setup_outputs, true);
  EXPECT_EQ(reply.recipe_id, 0);
  EXPECT_EQ(reply.types, (std::vector<std::string>{"DOUBLE", "NOT_FOUND"}));
  EXPECT_FALSE(session.output_recipe().has_value());
  EXPECT_EQ(session.recipes_created(), 0);
}

TEST_F(RtdeSessionTest, UnknownInputNameIsNotFoundAndClaimsNothing) {
  session.receive(encode(SetupInputsRequest{{"input_int_register_24", "no_such_input"}}));
  ASSERT_EQ(host.sent.size(), 1U);
  const auto reply = decode_setup_reply(payload_of(host.sent[0]), PacketType::setup_inputs, true);
  EXPECT_EQ(reply.recipe_id, 0);
  EXPECT_EQ(reply.types, (std::vector<std::string>{"INT32", "NOT_FOUND"}));
  EXPECT_EQ(host.events, (std::vector<std::string>{"claim 0", "send I"}));
  EXPECT_TRUE(host.mine.empty());
  EXPECT_TRUE(session.input_recipes().empty());
}

TEST_F(RtdeSessionTest, InputOwnedByAnotherClientIsInUse) {
  host.others.insert("input_int_register_25");
  session.receive(encode(SetupInputsRequest{{"input_int_register_24", "input_int_register_25"}}));
  ASSERT_EQ(host.sent.size(), 1U);
  const auto reply = decode_setup_reply(payload_of(host.sent[0]), PacketType::setup_inputs, true);
  EXPECT_EQ(reply.recipe_id, 0);
  EXPECT_EQ(reply.types, (std::vector<std::string>{"INT32", "IN_USE"}));
  EXPECT_TRUE(host.mine.empty());
}

TEST_F(RtdeSessionTest, InjectedRefusalAnswersNotFoundForEveryName) {
  negotiate_v2();
  host.refusal = RecipeRefusal::not_found;
  session.receive(encode(SetupOutputsRequest{125.0, {"timestamp", "actual_q"}}, 2));
  const auto reply = decode_setup_reply(payload_of(host.sent.at(0)), PacketType::setup_outputs, true);
  EXPECT_EQ(reply.recipe_id, 0);
  EXPECT_EQ(reply.types, (std::vector<std::string>{"NOT_FOUND", "NOT_FOUND"}));
  // Consumed: the next one is accepted.
  session.receive(encode(SetupOutputsRequest{125.0, {"timestamp", "actual_q"}}, 2));
  EXPECT_EQ(decode_setup_reply(payload_of(host.sent.at(1)), PacketType::setup_outputs, true).recipe_id, 1);
}

TEST_F(RtdeSessionTest, InputPackageBeforeSetupIsIgnoredWithOneWarning) {
  negotiate_v2();
  const Bytes pkg = packet('U', {0x07, 0x00, 0x00, 0x00, 0x01});
  session.receive(pkg);
  ASSERT_EQ(host.sent.size(), 1U);
  const auto m = decode_text_message(payload_of(host.sent[0]), 2);
  EXPECT_EQ(m.level, MessageLevel::warning);
  EXPECT_EQ(m.source, kRtdeServerSource);
  EXPECT_EQ(m.message, "data package for unknown input recipe 7 ignored");
  EXPECT_TRUE(host.writes.empty());
  // Once per id, so a client streaming at 500 Hz does not flood its own link.
  session.receive(pkg);
  session.receive(pkg);
  EXPECT_EQ(host.sent.size(), 1U);
  EXPECT_TRUE(host.writes.empty());
}

TEST_F(RtdeSessionTest, StartBeforeAnyRecipeIsRefusedWithAWarning) {
  session.receive(packet('S'));
  ASSERT_EQ(host.sent.size(), 2U);
  // v1 text message: level, then the message.
  const auto m = decode_text_message(payload_of(host.sent[0]), 1);
  EXPECT_EQ(m.level, MessageLevel::warning);
  EXPECT_EQ(m.message, "START refused: no output or input recipe is set up");
  EXPECT_EQ(host.sent[1], (Bytes{0x00, 0x04, 'S', 0x00}));
  EXPECT_FALSE(session.started());
  EXPECT_EQ(host.events, (std::vector<std::string>{"send M", "send S"}));  // streaming never switched on
}

TEST_F(RtdeSessionTest, StartRepliesBeforeStreamingAndPauseSwitchesOffBeforeReplying) {
  negotiate_v2();
  session.receive(encode(SetupOutputsRequest{125.0, {"timestamp"}}, 2));
  session.receive(packet('S'));
  session.receive(packet('P'));
  EXPECT_EQ(host.events, (std::vector<std::string>{"output 1", "send O", "send S", "streaming 1", "streaming 0",
                                                   "send P"}));
  EXPECT_EQ(host.sent.at(1), (Bytes{0x00, 0x04, 'S', 0x01}));
  EXPECT_EQ(host.sent.at(2), (Bytes{0x00, 0x04, 'P', 0x01}));
  EXPECT_FALSE(session.started());
}

TEST_F(RtdeSessionTest, OutputSetupWhileStartedIsRefused) {
  negotiate_v2();
  session.receive(encode(SetupOutputsRequest{125.0, {"timestamp"}}, 2));
  session.receive(packet('S'));
  host.sent.clear();
  session.receive(encode(SetupOutputsRequest{125.0, {"actual_q"}}, 2));
  ASSERT_EQ(host.sent.size(), 2U);
  EXPECT_EQ(decode_text_message(payload_of(host.sent[0]), 2).message,
            "output setup refused while synchronisation is running: pause first");
  EXPECT_EQ(decode_setup_reply(payload_of(host.sent[1]), PacketType::setup_outputs, true).recipe_id, 0);
  EXPECT_EQ(session.output_recipe()->names, (std::vector<std::string>{"timestamp"}));
}

TEST_F(RtdeSessionTest, FrequencyAboveMaximumIsClampedWithAWarning) {
  negotiate_v2();
  session.receive(encode(SetupOutputsRequest{2000.0, {"timestamp"}}, 2));
  ASSERT_EQ(host.sent.size(), 2U);
  EXPECT_EQ(decode_text_message(payload_of(host.sent[0]), 2).level, MessageLevel::warning);
  EXPECT_EQ(decode_setup_reply(payload_of(host.sent[1]), PacketType::setup_outputs, true).recipe_id, 1);
  EXPECT_DOUBLE_EQ(session.output_recipe()->frequency_hz, 500.0);
}

TEST_F(RtdeSessionTest, V1OutputReplyCarriesNoRecipeId) {
  session.receive(encode(SetupOutputsRequest{125.0, {"timestamp", "actual_q"}}, 1));
  ASSERT_EQ(host.sent.size(), 1U);
  EXPECT_EQ(host.sent[0], packet('O', ascii("DOUBLE,VECTOR6D")));
  EXPECT_DOUBLE_EQ(session.output_recipe()->frequency_hz, 125.0);
}

TEST_F(RtdeSessionTest, InputPackageIsDecodedAgainstItsRecipeAndWritten) {
  session.receive(encode(SetupInputsRequest{{"input_int_register_24", "input_double_register_24"}}));
  const auto reply = decode_setup_reply(payload_of(host.sent.at(0)), PacketType::setup_inputs, true);
  ASSERT_EQ(reply.recipe_id, 1);
  EXPECT_EQ(host.mine, (std::set<std::string>{"input_int_register_24", "input_double_register_24"}));
  session.receive(encode(DataPackage{1, {std::int32_t{-3}, 0.25}}, true));
  ASSERT_EQ(host.writes.size(), 1U);
  EXPECT_EQ(host.writes[0], (std::vector<RtdeValue>{std::int32_t{-3}, 0.25}));
  EXPECT_EQ(host.sent.size(), 1U);  // inputs are not answered
}

TEST_F(RtdeSessionTest, MalformedRequestsThrowProtocolError) {
  EXPECT_THROW(session.receive(Bytes{0x00, 0x02, 'V'}), ProtocolError);  // size below the header
  RtdeSession other(host, quiet());
  EXPECT_THROW(other.receive(packet('V', {0x02})), ProtocolError);  // version is a uint16
}

}  // namespace
}  // namespace softpick::sim
