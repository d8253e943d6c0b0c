#include "softpick/sim/rtde_server.hpp"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <chrono>
#include <condition_variable>
#include <list>
#include <span>
#include <mutex>
#include <thread>
#include <unordered_map>
#include <vector>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "softpick/net/socket.hpp"
#include "softpick/core/errors.hpp"
#include "sim/rtde_session.hpp"

namespace softpick::sim {

using namespace arm::rtde;  // NOLINT: this file is the RTDE server, everything here is RTDE
using Clock = std::chrono::steady_clock;

namespace {

Clock::duration to_duration(double seconds) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(std::max(0.0, seconds)));
}

}  // namespace

struct RtdeServer::Impl {
  struct Session;

  RtdeDataSource& source;
  RtdeServerConfig config;
  std::shared_ptr<spdlog::logger> log;

  std::mutex source_mutex;  // serialises every call into the data source
  net::TcpListener listener;
  std::thread accept_thread;
  std::atomic<bool> stopping{false};
  std::atomic<bool> stopped{false};

  mutable std::mutex sessions_mutex;
  std::list<std::unique_ptr<Session>> sessions;
  std::uint64_t next_session_id = 1;

  std::mutex inputs_mutex;
  std::unordered_map<std::string, std::uint64_t> input_owner;  // input name -> session id

  std::atomic<Clock::rep> stall_until{0};  // steady-clock ticks; 0 = no stall
  std::mutex refusal_mutex;
  std::optional<RecipeRefusal> refusal;

  std::atomic<std::uint64_t> sent{0};
  std::atomic<std::uint64_t> received{0};
  std::atomic<std::uint64_t> refused{0};
  std::atomic<std::uint64_t> idle_dropped{0};
  std::atomic<std::uint64_t> backoffs{0};

  Impl(RtdeDataSource& s, RtdeServerConfig c)
      : source(s), config(std::move(c)), log(config.logger ? config.logger : spdlog::default_logger()) {}

  std::optional<RecipeRefusal> take_refusal() {
    std::lock_guard lock(refusal_mutex);
    return std::exchange(refusal, std::nullopt);
  }

  bool stalled(Clock::time_point t) const {
    const Clock::rep until = stall_until.load();
    return until != 0 && t.time_since_epoch().count() < until;
  }

  void release_inputs(std::uint64_t session_id) {
    std::lock_guard lock(inputs_mutex);
    for (auto it = input_owner.begin(); it != input_owner.end();) {
      it = it->second == session_id ? input_owner.erase(it) : std::next(it);
    }
  }

  // ---- one client ------------------------------------------------------------------
  struct Session final : RtdeSessionHost {
    Impl& server;
    std::uint64_t id;
    net::TcpSocket socket;
    std::string peer;
    std::thread reader;
    std::thread streamer;
    std::atomic<bool> done{false};
    std::atomic<bool> reader_exited{false};
    std::atomic<bool> streamer_exited{false};
    std::atomic<int> protocol_version{1};  // a client that never negotiates speaks v1
    std::atomic<bool> streaming{false};  // mirrors `started`, for the idle check without state_mutex
    std::mutex send_mutex;

    std::mutex state_mutex;  // below
    std::condition_variable state_cv;
    bool started = false;
    std::uint64_t generation = 0;  // bumped on start/pause/new output recipe: restart the schedule
    std::optional<RtdeOutputRecipe> output;  // a copy of the handler's, for the streamer

    Session(Impl& s, std::uint64_t i, net::TcpSocket sock)
        : server(s), id(i), socket(std::move(sock)), peer(socket.peer()) {}

    void launch() {
      reader = std::thread([this] { read_loop(); });
      streamer = std::thread([this] { stream_loop(); });
    }

    bool finished() const { return reader_exited.load() && streamer_exited.load(); }

    // Ends the session (idempotent). A normal close logs at debug; `warn` for
    // the cases an operator should see (a client too slow to keep up).
    void end(const std::string& why, bool warn = false) {
      if (done.exchange(true)) return;
      if (warn) {
        server.log->warn("RTDE server: dropping {}: {}", peer, why);
      } else if (!why.empty()) {
        server.log->debug("RTDE server: closing {} ({})", peer, why);
      }
      socket.shutdown();
      server.release_inputs(id);
      {
        std::lock_guard lock(state_mutex);
        ++generation;
      }
      state_cv.notify_all();
    }

    void join() {
      if (reader.joinable()) reader.join();
      if (streamer.joinable()) streamer.join();
    }

    // From any thread (broadcast_text_message): the protocol version is the
    // handler's, mirrored in `protocol_version` by protocol_version_changed().
    void send_text(const TextMessage& m) { send(encode_server_text(m, protocol_version.load())); }

    // ---- requests ------------------------------------------------------------------
    // The bytes go to the handler (sim/rtde_session.hpp), which answers through
    // the callbacks below.
    void read_loop() noexcept {
      try {
        RtdeSession handler(*this, RtdeSessionConfig{server.config.max_protocol_version,
                                                     server.config.controller_version,
                                                     server.config.max_frequency_hz, server.config.v1_frequency_hz,
                                                     peer, server.log});
        std::vector<std::uint8_t> buffer(65536);
        const auto idle_limit = to_duration(server.config.idle_timeout_s);
        auto last_received = Clock::now();
        while (!done.load() && !server.stopping.load()) {
          const auto n = socket.recv_some(buffer, 0.1);
          if (!n) {
            // A client that connects and then says nothing holds a session slot
            // and two threads for nothing; one that streams may well be silent.
            if (server.config.idle_timeout_s > 0 && !streaming.load() && Clock::now() - last_received > idle_limit) {
              server.idle_dropped.fetch_add(1);
              end(fmt::format("idle: nothing received for {} s and not streaming", server.config.idle_timeout_s),
                  true);
              break;
            }
            continue;
          }
          if (*n == 0) {
            end("client closed the connection");
            break;
          }
          last_received = Clock::now();
          handler.receive(std::span(buffer.data(), *n));
        }
      } catch (const ProtocolError& e) {
        try {
          send_text({e.what(), kRtdeServerSource, MessageLevel::exception});
        } catch (...) {
        }
        end(fmt::format("protocol error: {}", e.what()), true);
      } catch (const std::exception& e) {
        end(e.what());
      } catch (...) {
        end("unknown exception in the reader");
      }
      end("");
      reader_exited = true;
    }

    // ---- RtdeSessionHost ---------------------------------------------------------
    void send(std::vector<std::uint8_t> packet) override {
      std::lock_guard lock(send_mutex);
      socket.send_all(packet, server.config.send_timeout_s);
    }

    void write_inputs(std::span<const std::string> names, std::span<const RtdeValue> values) override {
      {
        std::lock_guard lock(server.source_mutex);
        for (std::size_t i = 0; i < values.size(); ++i) {
          try {
            server.source.write(names[i], values[i]);
          } catch (const std::exception& e) {
            server.log->error("RTDE server: data source rejected {} = {} from {}: {}", names[i],
                              to_string(values[i]), peer, e.what());
          }
        }
      }
      server.received.fetch_add(1);
    }

    std::vector<bool> claim_inputs(std::span<const std::string> names, bool claim) override {
      std::vector<bool> in_use(names.size(), false);
      std::lock_guard lock(server.inputs_mutex);
      bool any = false;
      for (std::size_t i = 0; i < names.size(); ++i) {
        const auto owner = server.input_owner.find(names[i]);
        in_use[i] = owner != server.input_owner.end() && owner->second != id;
        any = any || in_use[i];
      }
      if (claim && !any) {
        for (const auto& name : names) server.input_owner[name] = id;
      }
      return in_use;
    }

    std::optional<RecipeRefusal> take_refusal() override { return server.take_refusal(); }

    void protocol_version_changed(int version) override { protocol_version = version; }

    void output_recipe_changed(const RtdeOutputRecipe& recipe) override {
      {
        std::lock_guard lock(state_mutex);
        output = recipe;
        ++generation;
      }
      state_cv.notify_all();
    }

    void streaming_changed(bool on) override {
      {
        std::lock_guard lock(state_mutex);
        started = on;
        streaming = on;
        ++generation;
      }
      state_cv.notify_all();
    }

    // ---- streaming ---------------------------------------------------------------
    std::vector<std::uint8_t> build_package(const RtdeOutputRecipe& r, int version) {
      DataPackage pkg;
      pkg.recipe_id = r.id;
      pkg.values.reserve(r.names.size());
      std::lock_guard lock(server.source_mutex);
      for (std::size_t i = 0; i < r.names.size(); ++i) {
        RtdeValue v = server.source.read(r.names[i]);
        if (type_of(v) != r.types[i]) {
          throw Error(fmt::format("data source returned {} {} for '{}', which is {}", type_name(type_of(v)),
                                  to_string(v), r.names[i], type_name(r.types[i])));
        }
        pkg.values.push_back(std::move(v));
      }
      return encode(pkg, version >= 2);
    }

    void stream_loop() noexcept {
      try {
        std::unique_lock lock(state_mutex);
        while (!done.load()) {
          state_cv.wait(lock, [&] { return done.load() || (started && output.has_value()); });
          if (done.load()) break;
          const RtdeOutputRecipe recipe = *output;
          const std::uint64_t gen = generation;
          const auto period = to_duration(1.0 / recipe.frequency_hz);
          auto t0 = Clock::now();
          if (const auto cycle = server.source.last_cycle()) {
            // Just after a control cycle, on the cycles' grid.
            constexpr auto kAfterCycle = std::chrono::microseconds(100);
            auto aligned = *cycle + kAfterCycle;
            while (aligned < t0) aligned += period;
            t0 = aligned;
          }
          std::int64_t k = 0;
          while (!done.load() && generation == gen) {
            const auto due = t0 + k * period;
            if (state_cv.wait_until(lock, due, [&] { return done.load() || generation != gen; })) break;
            const auto now = Clock::now();
            if (!server.stalled(now)) {
              lock.unlock();
              send(build_package(recipe, protocol_version.load()));
              server.sent.fetch_add(1);
              lock.lock();
            }
            // Next slot on the absolute grid; slots already past are dropped, as
            // the controller drops packages it could not send in time.
            const auto elapsed = Clock::now() - t0;
            k = std::max<std::int64_t>(k + 1, elapsed / period + 1);
          }
        }
      } catch (const TimeoutError& e) {
        end(fmt::format("client does not keep up: {}", e.what()), true);
      } catch (const LinkError& e) {
        end(e.what());
      } catch (const std::exception& e) {
        try {
          send_text({e.what(), kRtdeServerSource, MessageLevel::exception});
        } catch (...) {
        }
        server.log->error("RTDE server: {}: {}", peer, e.what());
        end(e.what());
      } catch (...) {
        end("unknown exception in the streamer");
      }
      streamer_exited = true;
    }
  };

  // ---- accept / reap --------------------------------------------------------------

  void accept_loop() noexcept {
    bool out_of_descriptors = false;  // warn once per episode, not 20 times a second
    while (!stopping.load()) {
      try {
        // TcpListener::accept returns nullopt both for "nothing to accept" and
        // for a failed accept4, leaving errno as accept4 set it; cleared first,
        // errno tells the two apart.
        errno = 0;
        auto socket = listener.accept(0.1);
        const int accept_errno = errno;
        reap();
        if (!socket) {
          if (accept_errno == EMFILE || accept_errno == ENFILE) {
            // The connection stays queued, so the listener polls readable at
            // once again: without a pause this loop would spin a core.
            if (!out_of_descriptors)
              log->warn("RTDE server: cannot accept a client: {}; retrying every {} s", std::strerror(accept_errno),
                        config.accept_backoff_s);
            out_of_descriptors = true;
            backoffs.fetch_add(1);
            std::this_thread::sleep_for(to_duration(config.accept_backoff_s));
          }
          continue;
        }
        out_of_descriptors = false;
        std::lock_guard lock(sessions_mutex);
        if (stopping.load()) break;
        const auto active = static_cast<std::size_t>(
            std::count_if(sessions.begin(), sessions.end(), [](const auto& s) { return !s->done.load(); }));
        if (active >= config.max_sessions) {
          refused.fetch_add(1);
          log->warn("RTDE server: refusing {}: {} sessions already (max_sessions)", socket->peer(), active);
          continue;  // the socket closes here, before any byte: the client sees the connection end
        }
        sessions.push_back(std::make_unique<Session>(*this, next_session_id++, std::move(*socket)));
        sessions.back()->launch();
      } catch (const std::exception& e) {
        log->error("RTDE server: accept failed: {}", e.what());
      }
    }
  }

  void reap() {
    std::list<std::unique_ptr<Session>> finished;
    {
      std::lock_guard lock(sessions_mutex);
      for (auto it = sessions.begin(); it != sessions.end();) {
        if ((*it)->finished()) {
          finished.push_back(std::move(*it));
          it = sessions.erase(it);
        } else {
          ++it;
        }
      }
    }
    for (auto& s : finished) s->join();
  }
};

// ---- RtdeServer ---------------------------------------------------------------------

RtdeServer::RtdeServer(RtdeDataSource& source, RtdeServerConfig config)
    : impl_(std::make_unique<Impl>(source, std::move(config))) {
  impl_->listener = net::TcpListener::listen(impl_->config.bind_host, impl_->config.port);
  impl_->log->info("RTDE server listening on {}:{} (protocol ≤ {}, controller {})", impl_->config.bind_host,
                   impl_->listener.port(), impl_->config.max_protocol_version,
                   to_string(impl_->config.controller_version));
  impl_->accept_thread = std::thread([this] { impl_->accept_loop(); });
}

RtdeServer::~RtdeServer() { stop(); }

std::uint16_t RtdeServer::port() const { return impl_->listener.port(); }
const std::string& RtdeServer::host() const { return impl_->config.bind_host; }

void RtdeServer::stop() {
  if (impl_->stopped.exchange(true)) return;
  impl_->stopping = true;
  impl_->listener.shutdown();
  if (impl_->accept_thread.joinable()) impl_->accept_thread.join();
  std::list<std::unique_ptr<Impl::Session>> sessions;
  {
    std::lock_guard lock(impl_->sessions_mutex);
    sessions.swap(impl_->sessions);
  }
  for (auto& s : sessions) s->end("server stopping");
  for (auto& s : sessions) s->join();
  impl_->listener.close();
}

std::size_t RtdeServer::client_count() const {
  std::lock_guard lock(impl_->sessions_mutex);
  return static_cast<std::size_t>(std::count_if(impl_->sessions.begin(), impl_->sessions.end(),
                                                [](const auto& s) { return !s->done.load(); }));
}

std::uint64_t RtdeServer::packages_sent() const { return impl_->sent.load(); }
std::uint64_t RtdeServer::packages_received() const { return impl_->received.load(); }
std::uint64_t RtdeServer::sessions_refused() const { return impl_->refused.load(); }
std::uint64_t RtdeServer::sessions_idle_dropped() const { return impl_->idle_dropped.load(); }
std::uint64_t RtdeServer::accept_backoffs() const { return impl_->backoffs.load(); }

void RtdeServer::drop_all_connections() {
  std::lock_guard lock(impl_->sessions_mutex);
  for (auto& s : impl_->sessions) s->end("fault injection: drop all connections");
}

void RtdeServer::stall_for(double duration_s) {
  impl_->stall_until = (Clock::now() + to_duration(duration_s)).time_since_epoch().count();
}

void RtdeServer::refuse_next_recipe(RecipeRefusal how) {
  std::lock_guard lock(impl_->refusal_mutex);
  impl_->refusal = how;
}

void RtdeServer::broadcast_text_message(const TextMessage& message) {
  std::lock_guard lock(impl_->sessions_mutex);
  for (auto& s : impl_->sessions) {
    if (s->done.load()) continue;
    try {
      s->send_text(message);
    } catch (const std::exception& e) {
      s->end(e.what());
    }
  }
}

}  // namespace softpick::sim
