// Limits of the simulated controller's servers: the RTDE server's session cap,
// idle timeout and its back-off when the process runs out of descriptors; the
// Modbus server serving other clients while one trickles its request; the
// script port's upload size limit. Waits are bounded polls for an event.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <arpa/inet.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "softpick/arm/modbus/modbus_client.hpp"
#include "softpick/arm/rtde/client.hpp"
#include "softpick/arm/rtde/variables.hpp"
#include "softpick/arm/script_uploader.hpp"
#include "softpick/core/errors.hpp"
#include "softpick/net/socket.hpp"
#include "softpick/sim/modbus_server.hpp"
#include "softpick/sim/rtde_server.hpp"
#include "softpick/sim/sim_controller.hpp"
#include "support/log_capture.hpp"
#include "support/temp_dir.hpp"

namespace softpick::sim {
namespace {
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using namespace arm::rtde;

class ZeroSource : public RtdeDataSource {
 public:
  RtdeValue read(std::string_view name) override { return zero_value(*output_type(name)); }
  void write(std::string_view, const RtdeValue&) override {}
};

template <class Pred>
bool eventually(Pred pred, double timeout_s = 3.0) {
  const auto deadline = Clock::now() + std::chrono::duration<double>(timeout_s);
  while (Clock::now() < deadline) {
    if (pred()) return true;
    std::this_thread::sleep_for(5ms);
  }
  return pred();
}

// True once the server closed the connection (EOF or reset) within timeout_s.
bool closed_by_peer(net::TcpSocket& s, double timeout_s) {
  std::array<std::uint8_t, 4096> buf{};
  const auto deadline = Clock::now() + std::chrono::duration<double>(timeout_s);
  try {
    while (Clock::now() < deadline) {
      const auto n = s.recv_some(buf, 0.05);
      if (n && *n == 0) return true;
    }
  } catch (const LinkError&) {
    return true;  // reset
  }
  return false;
}

void expect_streams(RtdeClient& client) {
  client.setup_outputs({"timestamp"}, 125.0);
  client.start();
  EXPECT_TRUE(client.wait_for_next_package(3.0).has_value());
}

// ---- RTDE -----------------------------------------------------------------------

TEST(RtdeServerLimits, ClientBeyondTheSessionCapIsClosedAndTheOthersKeepWorking) {
  ZeroSource source;
  RtdeServerConfig config;
  config.max_sessions = 2;
  RtdeServer server(source, config);
  RtdeClient a, b;
  a.connect("127.0.0.1", server.port(), 2.0);
  b.connect("127.0.0.1", server.port(), 2.0);
  auto extra = net::TcpSocket::connect("127.0.0.1", server.port(), 2.0);
  EXPECT_TRUE(closed_by_peer(extra, 3.0)) << "the third client was served beyond max_sessions = 2";
  EXPECT_EQ(server.sessions_refused(), 1u);
  expect_streams(a);
  expect_streams(b);
  EXPECT_EQ(server.client_count(), 2u);
  // A slot freed is a slot available again.
  b.disconnect();
  ASSERT_TRUE(eventually([&] { return server.client_count() == 1; }));
  RtdeClient c;
  c.connect("127.0.0.1", server.port(), 2.0);
  expect_streams(c);
}

TEST(RtdeServerLimits, SilentClientIsDroppedAfterTheIdleTimeout) {
  ZeroSource source;
  RtdeServerConfig config;
  config.idle_timeout_s = 0.3;
  RtdeServer server(source, config);
  const auto t0 = Clock::now();
  auto silent = net::TcpSocket::connect("127.0.0.1", server.port(), 2.0);
  EXPECT_TRUE(closed_by_peer(silent, 5.0)) << "a client that never sent anything is still connected";
  EXPECT_GE(Clock::now() - t0, 250ms) << "dropped before its idle timeout";
  EXPECT_EQ(server.sessions_idle_dropped(), 1u);
}

TEST(RtdeServerLimits, HandshakenButSilentClientIsDroppedStreamingOneIsNot) {
  ZeroSource source;
  RtdeServerConfig config;
  config.idle_timeout_s = 0.3;
  RtdeServer server(source, config);
  RtdeClient streaming, waiting;
  streaming.connect("127.0.0.1", server.port(), 2.0);
  streaming.setup_outputs({"timestamp"}, 125.0);
  streaming.start();  // from here on it only reads, as a real RTDE client does
  waiting.connect("127.0.0.1", server.port(), 2.0);  // negotiates, then says nothing
  ASSERT_TRUE(eventually([&] { return server.sessions_idle_dropped() == 1; }, 5.0));
  std::this_thread::sleep_for(500ms);  // well past the idle timeout for the streaming one too
  EXPECT_EQ(server.sessions_idle_dropped(), 1u);
  EXPECT_EQ(server.client_count(), 1u);
  EXPECT_TRUE(streaming.is_connected());
  EXPECT_TRUE(streaming.wait_for_next_package(2.0).has_value());
}

// Lowers the descriptor limit to just above what is open and fills it up, so
// every accept() fails with EMFILE; gives everything back on destruction.
class DescriptorsExhausted {
 public:
  DescriptorsExhausted() {
    ::getrlimit(RLIMIT_NOFILE, &original_);
    int highest = 0;
    for (const auto& e : std::filesystem::directory_iterator("/proc/self/fd"))
      highest = std::max(highest, std::stoi(e.path().filename().string()));
    rlimit lower = original_;
    lower.rlim_cur = static_cast<rlim_t>(highest + 16);
    EXPECT_EQ(::setrlimit(RLIMIT_NOFILE, &lower), 0) << std::strerror(errno);
    for (;;) {
      const int fd = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
      if (fd < 0) break;
      fds_.push_back(fd);
    }
  }
  ~DescriptorsExhausted() {
    for (int fd : fds_) ::close(fd);
    ::setrlimit(RLIMIT_NOFILE, &original_);
  }

 private:
  rlimit original_{};
  std::vector<int> fds_;
};

TEST(RtdeServerLimits, OutOfDescriptorsBacksOffInsteadOfSpinning) {
  ZeroSource source;
  RtdeServer server(source);
  // The client's socket exists before the descriptors run out; its connection
  // then waits in the listen queue that the server cannot accept from.
  const int client = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  ASSERT_GE(client, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(server.port());
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  std::uint64_t failed_accepts = 0;
  {
    DescriptorsExhausted exhausted;
    ASSERT_EQ(::connect(client, reinterpret_cast<const sockaddr*>(&addr), sizeof addr), 0) << std::strerror(errno);
    ASSERT_TRUE(eventually([&] { return server.accept_backoffs() >= 1; }));
    const std::uint64_t before = server.accept_backoffs();
    std::this_thread::sleep_for(500ms);
    failed_accepts = server.accept_backoffs() - before;
  }
  // Every failed accept is counted. Backing off 50 ms makes ~10 in these 0.5 s;
  // a loop that spins makes thousands (measured: ~27000 with the pause removed).
  // CPU time would be the direct measure, but on a loaded machine a spinning
  // thread gets too little of it to tell.
  EXPECT_LT(failed_accepts, 40u) << "the accept loop spins while out of descriptors";
  EXPECT_GE(failed_accepts, 2u) << "the accept loop stopped retrying";
  // Once descriptors are free again the waiting client is served.
  EXPECT_TRUE(eventually([&] { return server.client_count() == 1; }));
  ::close(client);
}

// ---- Modbus ----------------------------------------------------------------------

TEST(ModbusServerLimits, TricklingClientDoesNotDelayAnother) {
  ModbusServerOptions options;
  options.port = 0;
  options.request_timeout_s = 1.5;
  UrModbusServer server(options);
  server.write_general_purpose(130, 4242);
  // A read-holding-registers request sent one byte every 100 ms.
  const std::uint8_t request[] = {0x00, 0x01, 0x00, 0x00, 0x00, 0x06, 0x01, 0x03, 0x00, 130, 0x00, 0x01};
  auto trickler = net::TcpSocket::connect("127.0.0.1", static_cast<std::uint16_t>(server.port()), 2.0);
  std::atomic<bool> stop{false};
  std::thread trickle([&] {
    try {
      for (std::size_t i = 0; i < sizeof request && !stop.load(); ++i) {
        trickler.send_all(std::span(request + i, 1), 1.0);
        std::this_thread::sleep_for(100ms);
      }
    } catch (const Error&) {
    }
  });
  ModbusClient other;
  other.connect("127.0.0.1", server.port(), 2.0);
  double worst_ms = 0;
  for (int i = 0; i < 8; ++i) {
    const auto t0 = Clock::now();
    EXPECT_EQ(other.read_block<1>(130)[0], 4242);
    worst_ms = std::max(worst_ms, std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    std::this_thread::sleep_for(30ms);
  }
  stop = true;
  trickle.join();
  EXPECT_LT(worst_ms, 100.0) << "a request waited behind the trickling client";
}

TEST(ModbusServerLimits, ClientThatNeverFinishesItsRequestIsDropped) {
  ModbusServerOptions options;
  options.port = 0;
  options.request_timeout_s = 0.3;
  UrModbusServer server(options);
  auto partial = net::TcpSocket::connect("127.0.0.1", static_cast<std::uint16_t>(server.port()), 2.0);
  const std::uint8_t head[] = {0x00, 0x01, 0x00, 0x00, 0x00};
  partial.send_all(head, 1.0);
  EXPECT_TRUE(closed_by_peer(partial, 3.0)) << "a half-sent request holds its connection forever";
  ModbusClient other;
  other.connect("127.0.0.1", server.port(), 2.0);
  EXPECT_EQ(other.read_block<1>(130)[0], 0);
}

// ---- script port -----------------------------------------------------------------

std::string rendered_script() {
  return ScriptUploader(testing::source_dir() / "firmware" / "softpick.script", ScriptLink::rtde, 250).script();
}

// Sends `text` on a new connection to the script port and half-closes it; true
// once the controller closed its side.
bool send_script(const SimController& sim, const std::string& text) {
  auto s = net::TcpSocket::connect(sim.host(), static_cast<std::uint16_t>(sim.script_port()), 2.0);
  try {
    s.send_all(std::span(reinterpret_cast<const std::uint8_t*>(text.data()), text.size()), 5.0);
    ::shutdown(s.fd(), SHUT_WR);
  } catch (const LinkError&) {
    // The controller may close while the rest is still in flight.
  }
  return closed_by_peer(s, 5.0);
}

TEST(ScriptPortLimits, UploadBeyondOneMebibyteIsRefusedAndClosed) {
  testing::LogCapture logs;
  SimController sim;
  std::string huge = rendered_script();
  const std::string filler = "# " + std::string(1021, 'x') + "\n";  // 1 KiB of comment per line
  while (huge.size() <= (std::size_t{1} << 20)) huge += filler;
  EXPECT_TRUE(send_script(sim, huge));
  std::this_thread::sleep_for(200ms);
  EXPECT_FALSE(sim.snapshot().program_running) << "an oversized upload was run";
  EXPECT_TRUE(eventually([&] { return logs.contains("refused: more than 1048576 bytes"); }));
  // The port still takes a program of a normal size.
  send_script(sim, rendered_script());
  EXPECT_TRUE(eventually([&] { return sim.snapshot().program_running; }));
}

}  // namespace
}  // namespace softpick::sim
