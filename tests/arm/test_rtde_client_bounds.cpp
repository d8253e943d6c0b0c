// The RTDE client's queues against a fake controller that floods frames nobody
// asked for (issue 15, defect 7): memory stays bounded, the drops are counted,
// and the link keeps working.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "softpick/arm/rtde/client.hpp"
#include "softpick/arm/rtde/protocol.hpp"
#include "softpick/net/socket.hpp"

using namespace softpick;
using namespace softpick::arm::rtde;

namespace {

/// Accepts one client, agrees to protocol 2, floods `replies` unsolicited START
/// replies and `texts` text messages, then answers GET_URCONTROL_VERSION.
class FloodingController {
 public:
  FloodingController(int replies, int texts)
      : listener_(net::TcpListener::listen("127.0.0.1", 0)), thread_([this, replies, texts] { serve(replies, texts); }) {}
  ~FloodingController() {
    stop_ = true;
    listener_.shutdown();
    thread_.join();
  }
  std::uint16_t port() const { return listener_.port(); }
  bool flood_sent() const { return flooded_.load(); }

 private:
  void serve(int replies, int texts) {
    auto s = listener_.accept(10.0);
    if (!s) return;
    FrameSplitter splitter;
    std::vector<std::uint8_t> buffer(4096);
    while (!stop_) {
      const auto n = s->recv_some(buffer, 0.05);
      if (!n) continue;
      if (*n == 0) return;
      splitter.feed(std::span(buffer.data(), *n));
      while (auto f = splitter.next()) {
        if (f->type == static_cast<std::uint8_t>(PacketType::request_protocol_version)) {
          s->send_all(encode(RequestProtocolVersionReply{true}), 2.0);
          // A batch at a time: the client reads as fast as it can.
          std::vector<std::uint8_t> batch;
          for (int i = 0; i < replies; ++i) {
            const auto p = encode(StartReply{true});
            batch.insert(batch.end(), p.begin(), p.end());
          }
          for (int i = 0; i < texts; ++i) {
            const auto p = encode(TextMessage{"flood " + std::to_string(i), "fake", MessageLevel::info}, 2);
            batch.insert(batch.end(), p.begin(), p.end());
          }
          s->send_all(batch, 10.0);
          flooded_ = true;
        } else if (f->type == static_cast<std::uint8_t>(PacketType::get_urcontrol_version)) {
          s->send_all(encode(ControllerVersion{5, 15, 2, 0}), 2.0);
        }
      }
    }
  }

  net::TcpListener listener_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> flooded_{false};
  std::thread thread_;
};

}  // namespace

TEST(RtdeClientBounds, FloodOfUnsolicitedFramesIsBoundedAndCounted) {
  constexpr int kReplies = 20000, kTexts = 1000;
  FloodingController fake(kReplies, kTexts);
  RtdeClientOptions o;
  o.max_pending_replies = 64;
  o.max_text_messages = 256;
  RtdeClient client(o);
  client.connect("127.0.0.1", fake.port(), 5.0);
  // Every frame beyond the bounds is dropped and counted, oldest first.
  const std::uint64_t expected = (kReplies - 64) + (kTexts - 256);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (client.dropped_frame_count() < expected && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  // At most one frame of the batch is still being handled: let it land.
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  // One more when the flood arrived before connect() took its reply: that
  // reply held a place in the queue meanwhile (the awaited reply is kept).
  EXPECT_GE(client.dropped_frame_count(), expected);
  EXPECT_LE(client.dropped_frame_count(), expected + 1);
  const auto texts = client.take_text_messages();
  ASSERT_EQ(texts.size(), 256u);
  EXPECT_EQ(texts.back().message, "flood " + std::to_string(kTexts - 1));  // the newest kept
  EXPECT_EQ(texts.front().message, "flood " + std::to_string(kTexts - 256));
  // The link still answers requests: the flood did not crowd out the reply.
  EXPECT_EQ(client.controller_version(), (ControllerVersion{5, 15, 2, 0}));
  EXPECT_TRUE(client.is_connected()) << client.last_error();
}
