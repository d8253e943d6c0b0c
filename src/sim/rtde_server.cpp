#include "softpick/sim/rtde_server.hpp"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <list>
#include <map>
#include <mutex>
#include <set>
#include <thread>
#include <unordered_map>
#include <vector>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "softpick/net/socket.hpp"
#include "softpick/arm/rtde/variables.hpp"
#include "softpick/core/errors.hpp"

namespace softpick::sim {

using namespace arm::rtde;  // NOLINT: this file is the RTDE server, everything here is RTDE
using Clock = std::chrono::steady_clock;

namespace {

constexpr const char* kSource = "softpick-sim RTDE";

Clock::duration to_duration(double seconds) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(std::max(0.0, seconds)));
}

// v2 text fields are length-prefixed with a uint8.
TextMessage clipped(TextMessage m) {
  if (m.message.size() > 255) m.message.resize(255);
  if (m.source.size() > 255) m.source.resize(255);
  return m;
}

struct OutputRecipeState {
  std::uint8_t id = 0;
  std::vector<std::string> names;
  std::vector<RtdeType> types;
  double frequency_hz = 125.0;
};

struct InputRecipeState {
  std::vector<std::string> names;
  std::vector<RtdeType> types;
};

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
  struct Session {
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
    std::optional<OutputRecipeState> output;
    std::map<std::uint8_t, InputRecipeState> inputs;
    int recipes_created = 0;
    std::set<std::uint8_t> warned_unknown_ids;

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

    void send(const std::vector<std::uint8_t>& packet) {
      std::lock_guard lock(send_mutex);
      socket.send_all(packet, server.config.send_timeout_s);
    }

    void send_text(const TextMessage& m) { send(encode(clipped(m), protocol_version.load())); }

    void warn_client(const std::string& text) {
      server.log->warn("RTDE server → {}: {}", peer, text);
      send_text({text, kSource, MessageLevel::warning});
    }

    // ---- requests ------------------------------------------------------------------
    void read_loop() noexcept {
      try {
        FrameSplitter splitter;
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
          splitter.feed(std::span(buffer.data(), *n));
          while (auto frame = splitter.next()) handle(*frame);
        }
      } catch (const ProtocolError& e) {
        try {
          send_text({e.what(), kSource, MessageLevel::exception});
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

    void handle(const Frame& f) {
      switch (static_cast<PacketType>(f.type)) {
        case PacketType::request_protocol_version: {
          const auto req = decode_request_protocol_version(f.payload);
          const bool ok = req.version >= 1 && req.version <= server.config.max_protocol_version;
          if (ok) protocol_version = req.version;
          send(encode(RequestProtocolVersionReply{ok}));
          return;
        }
        case PacketType::get_urcontrol_version:
          send(encode(server.config.controller_version));
          return;
        case PacketType::setup_outputs: setup_outputs(f); return;
        case PacketType::setup_inputs: setup_inputs(f); return;
        case PacketType::start: {
          bool ok = false;
          {
            std::lock_guard lock(state_mutex);
            ok = output.has_value() || !inputs.empty();
          }
          if (!ok) warn_client("START refused: no output or input recipe is set up");
          // The reply goes out before the first data package, as a controller
          // sends it: the streamer starts only after it.
          send(encode(StartReply{ok}));
          if (ok) {
            {
              std::lock_guard lock(state_mutex);
              started = true;
              streaming = true;
              ++generation;
            }
            state_cv.notify_all();
          }
          return;
        }
        case PacketType::pause: {
          {
            std::lock_guard lock(state_mutex);
            started = false;
            streaming = false;
            ++generation;
          }
          state_cv.notify_all();
          send(encode(PauseReply{true}));
          return;
        }
        case PacketType::data_package: on_input(f); return;
        case PacketType::text_message: {
          const auto m = decode_text_message(f.payload, protocol_version.load());
          server.log->info("RTDE client {} [{}] {}: {}", peer, m.source, level_name(m.level), m.message);
          return;
        }
      }
      server.log->warn("RTDE server: {} sent {} ({} bytes), ignored", peer, packet_type_name(f.type),
                       f.payload.size());
    }

    std::uint8_t allocate_recipe_id() {
      // Ids 1..255 per client; 0 is the protocol's "failed".
      if (recipes_created >= 255) return 0;
      return static_cast<std::uint8_t>(++recipes_created);
    }

    void setup_outputs(const Frame& f) {
      const int version = protocol_version.load();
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
      double frequency_hz = version >= 2 ? req.frequency_hz : server.config.v1_frequency_hz;
      if (!std::isfinite(frequency_hz) || frequency_hz <= 0.0) {
        warn_client(fmt::format("output frequency {} Hz is not positive: setup refused", frequency_hz));
        ok = false;
      } else if (frequency_hz > server.config.max_frequency_hz) {
        warn_client(fmt::format("output frequency {} Hz is above the {} Hz maximum: clamped", frequency_hz,
                                server.config.max_frequency_hz));
        frequency_hz = server.config.max_frequency_hz;
      }
      if (auto refusal = server.take_refusal()) {
        ok = false;
        if (*refusal == RecipeRefusal::not_found) std::fill(reply.types.begin(), reply.types.end(), kNotFound);
      }
      bool running = false;
      {
        std::lock_guard lock(state_mutex);
        running = started;
      }
      if (ok && running) {
        ok = false;
        warn_client("output setup refused while synchronisation is running: pause first");
      }
      {
        std::lock_guard lock(state_mutex);
        reply.recipe_id = ok ? allocate_recipe_id() : 0;
        if (reply.recipe_id != 0) {
          output = OutputRecipeState{reply.recipe_id, req.names, types, frequency_hz};
          ++generation;
        }
      }
      state_cv.notify_all();
      send(encode(reply, PacketType::setup_outputs, version >= 2));
    }

    void setup_inputs(const Frame& f) {
      const auto req = decode_setup_inputs_request(f.payload);
      SetupReply reply;
      std::vector<RtdeType> types;
      bool ok = !req.names.empty();
      const auto refusal = server.take_refusal();
      {
        std::lock_guard lock(server.inputs_mutex);
        for (const auto& name : req.names) {
          const auto t = input_type(name);
          const auto owner = server.input_owner.find(name);
          if (!t || (refusal && *refusal == RecipeRefusal::not_found)) {
            reply.types.emplace_back(kNotFound);
            ok = false;
          } else if (owner != server.input_owner.end() && owner->second != id) {
            reply.types.emplace_back(kInUse);
            ok = false;
          } else {
            reply.types.emplace_back(type_name(*t));
            types.push_back(*t);
          }
        }
        if (refusal) ok = false;
        if (ok) {
          std::lock_guard state(state_mutex);
          reply.recipe_id = allocate_recipe_id();
          if (reply.recipe_id != 0) {
            for (const auto& name : req.names) server.input_owner[name] = id;
            inputs[reply.recipe_id] = InputRecipeState{req.names, types};
          }
        }
      }
      send(encode(reply, PacketType::setup_inputs, true));
    }

    void on_input(const Frame& f) {
      const std::uint8_t recipe_id = peek_recipe_id(f.payload);
      InputRecipeState recipe;
      bool known = false;
      bool first_unknown = false;
      {
        std::lock_guard lock(state_mutex);
        const auto it = inputs.find(recipe_id);
        known = it != inputs.end();
        if (known) {
          recipe = it->second;
        } else {
          first_unknown = warned_unknown_ids.insert(recipe_id).second;
        }
      }
      if (!known) {
        // Once per id: a client streaming at 500 Hz would otherwise flood its own link.
        if (first_unknown) warn_client(fmt::format("data package for unknown input recipe {} ignored", recipe_id));
        return;
      }
      const DataPackage pkg = decode_data_package(f.payload, recipe.types, true);
      std::lock_guard lock(server.source_mutex);
      for (std::size_t i = 0; i < pkg.values.size(); ++i) {
        try {
          server.source.write(recipe.names[i], pkg.values[i]);
        } catch (const std::exception& e) {
          server.log->error("RTDE server: data source rejected {} = {} from {}: {}", recipe.names[i],
                            to_string(pkg.values[i]), peer, e.what());
        }
      }
      server.received.fetch_add(1);
    }

    // ---- streaming ---------------------------------------------------------------
    std::vector<std::uint8_t> build_package(const OutputRecipeState& r, int version) {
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
          const OutputRecipeState recipe = *output;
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
              const auto packet = build_package(recipe, protocol_version.load());
              send(packet);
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
          send_text({e.what(), kSource, MessageLevel::exception});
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
