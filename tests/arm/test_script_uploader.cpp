#include <gtest/gtest.h>

#include <array>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <thread>

#include "softpick/net/socket.hpp"
#include "softpick/arm/register_map.hpp"
#include "softpick/arm/script_uploader.hpp"
#include "softpick/core/errors.hpp"
#include "support/temp_dir.hpp"

namespace softpick {
namespace {

using softpick::testing::TempDir;

const std::string kVersion = std::to_string(regs::kContractVersion);

std::string small_template(const std::string& contract = kVersion) {
  return "def p():\n"
         "  # softpick-contract: " +
         contract +
         "\n"
         "  # softpick-link: @LINK@\n"
         "  # softpick-watchdog-ms: @WATCHDOG_MS@\n"
         "  global LINK = \"@LINK@\"\n"
         "  global WATCHDOG_MS = @WATCHDOG_MS@\n"
         "end";  // no final newline: render_script adds it
}

std::string read_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Runs `body` and returns the message of the InputError it throws ("" and a
// test failure when it throws nothing or something else).
template <typename F>
std::string input_error_of(F&& body) {
  try {
    body();
  } catch (const InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected InputError, got: " << e.what();
    return "";
  }
  ADD_FAILURE() << "expected InputError, nothing thrown";
  return "";
}

TEST(ScriptUploader, LinkNames) {
  EXPECT_EQ(to_string(ScriptLink::rtde), "rtde");
  EXPECT_EQ(to_string(ScriptLink::modbus), "modbus");
}

TEST(ScriptUploader, RenderSubstitutesEveryPlaceholderAndEndsWithNewline) {
  const std::string rendered = render_script(small_template(), ScriptLink::modbus, 250);
  EXPECT_EQ(rendered,
            "def p():\n"
            "  # softpick-contract: " +
                kVersion +
                "\n"
                "  # softpick-link: modbus\n"
                "  # softpick-watchdog-ms: 250\n"
                "  global LINK = \"modbus\"\n"
                "  global WATCHDOG_MS = 250\n"
                "end\n");
  // A text that already ends with a newline gets no second one.
  EXPECT_EQ(render_script(rendered, ScriptLink::modbus, 250), rendered);
}

TEST(ScriptUploader, RendersTheFirmwareForBothLinks) {
  const std::string firmware = read_file(softpick::testing::source_dir() / "firmware/softpick.script");
  ASSERT_FALSE(firmware.empty());
  for (const ScriptLink link : {ScriptLink::rtde, ScriptLink::modbus}) {
    const std::string rendered = render_script(firmware, link, 180, "softpick.script");
    EXPECT_EQ(rendered.find('@'), std::string::npos);
    EXPECT_NE(rendered.find("global LINK = \"" + std::string(to_string(link)) + "\"\n"), std::string::npos);
    EXPECT_NE(rendered.find("global WATCHDOG_MS = 180\n"), std::string::npos);
    const ScriptHeader h = parse_script_header(rendered);
    EXPECT_EQ(h.contract_version, regs::kContractVersion);
    EXPECT_EQ(h.link, link);
    EXPECT_EQ(h.watchdog_ms, 180);
  }
  // One def…end block, plain ASCII (the controller's parser is not asked to
  // cope with anything else).
  EXPECT_EQ(firmware.rfind("def softpick():\n", 0), 0u);
  EXPECT_EQ(firmware.substr(firmware.size() - 4), "end\n");
  for (const char c : firmware) ASSERT_TRUE(static_cast<unsigned char>(c) < 0x80) << "non-ASCII byte in firmware";
}

TEST(ScriptUploader, RendersTheValveOutputIntoTheFirmwareAndItsHeader) {
  const std::string firmware = read_file(softpick::testing::source_dir() / "firmware/softpick.script");
  const ScriptValve tool1{ScriptValveOutput::tool, 1, false};
  const std::string rendered = render_script(firmware, ScriptLink::rtde, 250, "softpick.script", tool1);
  EXPECT_NE(rendered.find("global VALVE_OUTPUT = \"tool\"\n"), std::string::npos);
  EXPECT_NE(rendered.find("global VALVE_PIN = 1\n"), std::string::npos);
  EXPECT_NE(rendered.find("global VALVE_SAFE_STATE = \"hold\"\n"), std::string::npos);
  const ScriptHeader h = parse_script_header(rendered);
  EXPECT_EQ(h.valve, tool1);
  EXPECT_EQ(describe(h.valve), "tool:1");
  // Without a valve the program is told "none" (it then never touches an output).
  const ScriptHeader none = parse_script_header(render_script(firmware, ScriptLink::rtde, 250));
  EXPECT_EQ(none.valve.output, ScriptValveOutput::none);
  EXPECT_TRUE(none.valve.vent_on_watchdog);
}

TEST(ScriptUploader, ValveErrorsNameThePinAndTheLine) {
  const std::string firmware = read_file(softpick::testing::source_dir() / "firmware/softpick.script");
  EXPECT_NE(input_error_of([&] {
              render_script(firmware, ScriptLink::rtde, 250, "softpick.script", {ScriptValveOutput::tool, 2, true});
            }).find("valve pin 2 is outside the tool digital outputs 0..1"),
            std::string::npos);
  EXPECT_NE(input_error_of([&] {
              render_script(firmware, ScriptLink::rtde, 250, "x", {ScriptValveOutput::standard, 8, true});
            }).find("outside the standard digital outputs 0..7"),
            std::string::npos);
  const std::string base = "# softpick-contract: 5\n# softpick-link: rtde\n# softpick-watchdog-ms: 250\n";
  EXPECT_NE(input_error_of([&] { parse_script_header(base + "# softpick-valve: relay:3\n", "v.script"); })
                .find("v.script:4: softpick-valve 'relay:3' is not none, standard:PIN or tool:PIN"),
            std::string::npos);
  EXPECT_NE(input_error_of([&] { parse_script_header(base + "# softpick-valve: tool:x\n"); }).find("no integer pin"),
            std::string::npos);
  EXPECT_NE(input_error_of([&] { parse_script_header(base + "# softpick-valve-safe-state: drop\n"); })
                .find("'drop' is neither vent nor hold"),
            std::string::npos);
  // A script without the valve lines cannot drive a valve the config wires.
  EXPECT_NE(input_error_of([&] {
              render_script(small_template(), ScriptLink::rtde, 250, "old.script", {ScriptValveOutput::tool, 0, true});
            }).find("wires the valve to robot output tool:0, but the script's header says softpick-valve none"),
            std::string::npos);
}

TEST(ScriptUploader, ParsesHeaderWithCrlfAndSpacing) {
  const ScriptHeader h = parse_script_header(
      "def p():\r\n"
      "#softpick-watchdog-ms:   40\r\n"
      "  #   softpick-contract: 17 \r\n"
      "\t# softpick-link: rtde\r\n"
      "end\r\n");
  EXPECT_EQ(h.contract_version, 17);
  EXPECT_EQ(h.link, ScriptLink::rtde);
  EXPECT_EQ(h.watchdog_ms, 40);
}

TEST(ScriptUploader, HeaderErrorsNameTheLineAndValue) {
  const std::string ok = "# softpick-contract: 3\n# softpick-link: modbus\n# softpick-watchdog-ms: 250\n";
  auto with = [&](const std::string& from, const std::string& to) {
    std::string s = ok;
    s.replace(s.find(from), from.size(), to);
    return s;
  };
  EXPECT_NE(input_error_of([&] {
              parse_script_header(with("# softpick-link: modbus\n", ""), "x.script");
            }).find("x.script: no '# softpick-link:' header line"),
            std::string::npos);
  EXPECT_NE(input_error_of([&] {
              parse_script_header(ok + "# softpick-contract: 3\n", "x.script");
            }).find("x.script:4: '# softpick-contract:' repeated (first at line 1)"),
            std::string::npos);
  EXPECT_NE(input_error_of([&] {
              parse_script_header(with("modbus", "ethercat"), "x.script");
            }).find("x.script:2: softpick-link 'ethercat' is neither rtde nor modbus"),
            std::string::npos);
  EXPECT_NE(input_error_of([&] { parse_script_header(with("modbus", "@LINK@")); }).find("placeholder @LINK@"),
            std::string::npos);
  EXPECT_NE(
      input_error_of([&] { parse_script_header(with("250", "@WATCHDOG_MS@")); }).find("placeholder @WATCHDOG_MS@"),
      std::string::npos);
  EXPECT_NE(input_error_of([&] { parse_script_header(with("250", "0")); }).find("'0' is not an integer in 1..65535"),
            std::string::npos);
  EXPECT_NE(input_error_of([&] { parse_script_header(with("250", "65536")); }).find("'65536'"), std::string::npos);
  EXPECT_NE(input_error_of([&] {
              parse_script_header(with("contract: 3", "contract: three"));
            }).find("softpick-contract 'three' is not an integer"),
            std::string::npos);
}

TEST(ScriptUploader, WrongContractIsRefusedWithBothNumbers) {
  const int wrong = regs::kContractVersion + 1;
  const std::string message = input_error_of(
      [&] { render_script(small_template(std::to_string(wrong)), ScriptLink::rtde, 250, "old.script"); });
  EXPECT_NE(message.find("old.script"), std::string::npos) << message;
  EXPECT_NE(message.find("implements register contract " + std::to_string(wrong)), std::string::npos) << message;
  EXPECT_NE(message.find("speaks contract " + kVersion), std::string::npos) << message;
}

TEST(ScriptUploader, RefusesLeftoverPlaceholdersAndMismatchedHeader) {
  const std::string unknown =
      input_error_of([&] { render_script(small_template() + "\n  x = @GRIPPER_PIN@\n", ScriptLink::rtde, 250); });
  EXPECT_NE(unknown.find(":8: unknown placeholder @GRIPPER_PIN@"), std::string::npos) << unknown;

  std::string fixed_link = small_template();
  fixed_link.replace(fixed_link.find("softpick-link: @LINK@"), 21, "softpick-link: rtde");
  const std::string mismatch = input_error_of([&] { render_script(fixed_link, ScriptLink::modbus, 250); });
  EXPECT_NE(mismatch.find("header says softpick-link rtde but the script was rendered for modbus"), std::string::npos)
      << mismatch;
}

TEST(ScriptUploader, WatchdogRange) {
  EXPECT_EQ(watchdog_ms_from_seconds(0.25), 250);
  EXPECT_EQ(watchdog_ms_from_seconds(0.0014), 1);
  EXPECT_EQ(watchdog_ms_from_seconds(65.535), 65535);
  EXPECT_NE(input_error_of([] { watchdog_ms_from_seconds(0.0004); }).find("0.0004 s"), std::string::npos);
  EXPECT_NE(input_error_of([] { watchdog_ms_from_seconds(66.0); }).find("66 s"), std::string::npos);
  input_error_of([] { watchdog_ms_from_seconds(std::numeric_limits<double>::quiet_NaN()); });
  EXPECT_NE(input_error_of([] { render_script(small_template(), ScriptLink::rtde, 0); }).find("0 ms"),
            std::string::npos);
}

TEST(ScriptUploader, MissingFileIsNamed) {
  TempDir dir;
  const auto missing = dir / "firmware/nope.script";
  const std::string message = input_error_of([&] { ScriptUploader(missing, ScriptLink::rtde, 250); });
  EXPECT_NE(message.find(missing.string()), std::string::npos) << message;
  EXPECT_NE(message.find("no such file"), std::string::npos) << message;
}

// A stand-in for the controller's secondary interface: accepts one connection
// and records everything until the client half-closes.
class RecordingServer {
 public:
  RecordingServer() : listener_(net::TcpListener::listen("127.0.0.1", 0)) {
    thread_ = std::thread([this] {
      auto peer = listener_.accept(5.0);
      if (!peer) return;
      std::array<std::uint8_t, 8192> buffer{};
      for (;;) {
        const auto n = peer->recv_some(buffer, 5.0);
        if (!n || *n == 0) break;
        received_.append(reinterpret_cast<const char*>(buffer.data()), *n);
      }
    });
  }
  ~RecordingServer() {
    if (thread_.joinable()) {
      listener_.shutdown();
      thread_.join();
    }
  }
  std::uint16_t port() const { return listener_.port(); }
  /// Waits for the connection to end and returns what arrived.
  const std::string& received() {
    if (thread_.joinable()) thread_.join();
    return received_;
  }

 private:
  net::TcpListener listener_;
  std::thread thread_;
  std::string received_;
};

TEST(ScriptUploader, UploadSendsExactlyTheRenderedText) {
  TempDir dir;
  const std::string text = small_template();
  const auto file = dir.write("softpick.script", text);
  const ScriptUploader uploader(file, ScriptLink::modbus, 300);

  // The expectation is built here, not by the code under test.
  std::string expected = text;
  for (std::size_t at; (at = expected.find("@LINK@")) != std::string::npos;) expected.replace(at, 6, "modbus");
  for (std::size_t at; (at = expected.find("@WATCHDOG_MS@")) != std::string::npos;) expected.replace(at, 13, "300");
  expected += "\n";
  EXPECT_EQ(uploader.script(), expected);
  EXPECT_EQ(uploader.header().link, ScriptLink::modbus);
  EXPECT_EQ(uploader.header().watchdog_ms, 300);

  RecordingServer server;
  uploader.upload("127.0.0.1", server.port(), 2.0);
  EXPECT_EQ(server.received(), expected);
}

TEST(ScriptUploader, UploadsTheWholeFirmwareAndALargeScript) {
  TempDir dir;
  // ~180 kB: far more than one socket buffer, so send_all must loop and the
  // uploader must wait for the acknowledgement of all of it.
  std::string filler;
  for (int i = 0; i < 3000; ++i) filler += "  # filler " + std::to_string(i) + std::string(48, '.') + "\n";
  std::string big = small_template();
  big.insert(big.rfind("end"), filler);
  const auto big_file = dir.write("big.script", big);
  const ScriptUploader big_uploader(big_file, ScriptLink::rtde, 250);
  ASSERT_GT(big_uploader.script().size(), 100000u);
  {
    RecordingServer server;
    big_uploader.upload("127.0.0.1", server.port(), 2.0);
    EXPECT_EQ(server.received(), big_uploader.script());
  }
  const ScriptUploader firmware(softpick::testing::source_dir() / "firmware/softpick.script", ScriptLink::rtde, 250);
  RecordingServer server;
  firmware.upload("127.0.0.1", server.port(), 2.0);
  EXPECT_EQ(server.received(), firmware.script());
}

TEST(ScriptUploader, ConnectionRefusedIsALinkErrorNamingHostAndPort) {
  TempDir dir;
  const ScriptUploader uploader(dir.write("softpick.script", small_template()), ScriptLink::rtde, 250);
  std::uint16_t closed_port = 0;
  {
    auto listener = net::TcpListener::listen("127.0.0.1", 0);
    closed_port = listener.port();
  }  // closed again: nothing listens there now
  try {
    uploader.upload("127.0.0.1", closed_port, 1.0);
    FAIL() << "upload to a closed port succeeded";
  } catch (const TimeoutError& e) {
    FAIL() << "refusal reported as a timeout: " << e.what();
  } catch (const LinkError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("uploading softpick.script to 127.0.0.1:" + std::to_string(closed_port)), std::string::npos)
        << message;
    EXPECT_NE(message.find("refused"), std::string::npos) << message;
  }
}

TEST(ScriptUploader, UploadTimeoutMustBeSane) {
  TempDir dir;
  const ScriptUploader uploader(dir.write("softpick.script", small_template()), ScriptLink::rtde, 250);
  EXPECT_NE(input_error_of([&] { uploader.upload("127.0.0.1", 1, 0.0); }).find("(0, 60]"), std::string::npos);
  EXPECT_NE(input_error_of([&] { uploader.upload("127.0.0.1", 1, 61.0); }).find("61 s"), std::string::npos);
}

}  // namespace
}  // namespace softpick
