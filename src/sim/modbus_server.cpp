#include "softpick/sim/modbus_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <condition_variable>
#include <cmath>
#include <cstring>
#include <fmt/format.h>
#include <mutex>
#include <optional>
#include <spdlog/spdlog.h>
#include <thread>

#include "softpick/arm/register_map.hpp"
#include "softpick/core/errors.hpp"

namespace softpick {
namespace {

using Clock = std::chrono::steady_clock;

std::string errno_text(int err) { return std::strerror(err); }

void check_general_purpose(int first, int count) {
  if (count < 1 || first < regs::kMbFirstRegister || first + count - 1 > regs::kMbLastRegister) {
    throw InputError(fmt::format("simulated UR Modbus server: registers {}..{} are not general purpose ({}..{})",
                                 first, first + count - 1, regs::kMbFirstRegister, regs::kMbLastRegister));
  }
}

// True when the request writes nothing, or writes only general-purpose
// registers. UR's server refuses writes to its robot-state registers.
bool writes_only_general_purpose(const std::uint8_t* req, int length, int header) {
  auto u16 = [&](int i) { return (req[i] << 8) | req[i + 1]; };
  auto in_gp = [](int first, int count) {
    return count >= 1 && first >= regs::kMbFirstRegister && first + count - 1 <= regs::kMbLastRegister;
  };
  if (length < header + 1) return true;
  switch (req[header]) {
    case MODBUS_FC_WRITE_SINGLE_REGISTER:
    case MODBUS_FC_MASK_WRITE_REGISTER:
      return length >= header + 3 && in_gp(u16(header + 1), 1);
    case MODBUS_FC_WRITE_MULTIPLE_REGISTERS:
      return length >= header + 5 && in_gp(u16(header + 1), u16(header + 3));
    case MODBUS_FC_WRITE_AND_READ_REGISTERS:
      return length >= header + 9 && in_gp(u16(header + 5), u16(header + 7));
    default:
      return true;  // reads; coils and discrete inputs are not mapped at all
  }
}

}  // namespace

struct UrModbusServer::Impl {
  // One connected client: its socket and the bytes of the request being received.
  struct Client {
    int fd = -1;
    std::string peer;
    std::vector<std::uint8_t> pending;  // bytes received, not yet a whole request
    Clock::time_point request_started;  // when the first of `pending` arrived
  };

  ModbusServerOptions options;
  int listen_fd = -1;
  int wake_read = -1;
  int wake_write = -1;
  // libmodbus writes its replies to a socket; it gets this local pair's end so a
  // reply is built under the register mutex without ever touching a client's
  // socket, and sent to the client after the mutex is released.
  int reply_in = -1;   // libmodbus writes here
  int reply_out = -1;  // the loop reads the reply here
  int port = 0;
  modbus_t* ctx = nullptr;               // framing only; its socket is reply_in
  modbus_mapping_t* mapping = nullptr;   // guarded by mu
  mutable std::mutex mu;

  std::atomic<bool> stopping{false};
  std::atomic<Clock::rep> stall_until{0};
  std::atomic<std::int64_t> word_gap_ns{-1};  // < 0: a write request lands whole
  std::atomic<std::uint64_t> answered{0};
  std::atomic<int> clients_open{0};

  std::mutex control_mu;
  std::condition_variable control_cv;
  std::uint64_t drop_requested = 0;  // guarded by control_mu
  std::uint64_t drop_done = 0;       // guarded by control_mu
  bool loop_exited = false;          // guarded by control_mu

  std::thread thread;

  ~Impl() {
    for (int fd : {listen_fd, wake_read, wake_write, reply_in, reply_out}) {
      if (fd >= 0) ::close(fd);
    }
    if (ctx) {
      modbus_set_socket(ctx, -1);  // reply_in is closed above
      modbus_free(ctx);
    }
    if (mapping) modbus_mapping_free(mapping);
  }

  void wake() const noexcept {
    const char byte = 1;
    // A full pipe already holds a pending wake-up, so a failed write is harmless.
    [[maybe_unused]] const auto n = ::write(wake_write, &byte, 1);
  }

  bool stalled() const noexcept { return Clock::now().time_since_epoch().count() < stall_until.load(); }

  Clock::duration request_timeout() const {
    return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options.request_timeout_s));
  }

  static std::string peer_of(int fd) {
    sockaddr_in addr{};
    socklen_t len = sizeof addr;
    char name[INET_ADDRSTRLEN] = "?";
    if (::getpeername(fd, reinterpret_cast<sockaddr*>(&addr), &len) == 0)
      ::inet_ntop(AF_INET, &addr.sin_addr, name, sizeof name);
    return fmt::format("{}:{}", name, ntohs(addr.sin_port));
  }

  // The reply to one whole request (MBAP header included), built by libmodbus
  // under the register mutex; empty when libmodbus answers nothing.
  std::vector<std::uint8_t> reply_to(const std::uint8_t* request, int length) {
    // libmodbus reads a request by its function code's layout, which may claim
    // more bytes than the frame holds: give it a zero-padded full-size buffer.
    std::array<std::uint8_t, MODBUS_TCP_MAX_ADU_LENGTH> query{};
    std::copy(request, request + length, query.begin());
    const int header = modbus_get_header_length(ctx);
    if (word_gap_ns.load() >= 0 && writes_only_general_purpose(query.data(), length, header))
      apply_word_by_word(query.data(), length, header);
    int rc = 0;
    {
      std::lock_guard lock(mu);
      if (writes_only_general_purpose(query.data(), length, modbus_get_header_length(ctx))) {
        rc = modbus_reply(ctx, query.data(), length, mapping);
      } else {
        rc = modbus_reply_exception(ctx, query.data(), MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS);
      }
    }
    std::vector<std::uint8_t> reply(MODBUS_TCP_MAX_ADU_LENGTH);
    const ssize_t n = rc <= 0 ? 0 : ::recv(reply_out, reply.data(), reply.size(), MSG_DONTWAIT);
    reply.resize(n > 0 ? static_cast<std::size_t>(n) : 0);
    return reply;
  }

  // A write-multiple request's words stored one at a time, ascending, with the
  // register mutex released and a pause between them, so that the owner (the
  // script's twin) can read a block half old and half new, as a controller
  // whose Modbus server and program threads interleave may. The reply that
  // follows stores the same words again, which changes nothing.
  void apply_word_by_word(const std::uint8_t* req, int length, int header) {
    if (length < header + 6 || req[header] != MODBUS_FC_WRITE_MULTIPLE_REGISTERS) return;
    auto u16 = [&](int i) { return static_cast<std::uint16_t>((req[i] << 8) | req[i + 1]); };
    const int first = u16(header + 1);
    const int count = u16(header + 3);
    if (length < header + 6 + 2 * count) return;  // malformed: libmodbus answers it
    const auto gap = std::chrono::nanoseconds(word_gap_ns.load());
    for (int i = 0; i < count; ++i) {
      {
        std::lock_guard lock(mu);
        mapping->tab_registers[first + i] = u16(header + 6 + 2 * i);
      }
      if (i + 1 < count) std::this_thread::sleep_for(gap);
    }
  }

  // Reads what the client sent and answers every whole request in it. False when
  // the connection must be closed.
  bool serve(Client& c) {
    std::array<std::uint8_t, 1024> buf{};
    const ssize_t n = ::recv(c.fd, buf.data(), buf.size(), MSG_DONTWAIT);
    if (n == 0) return false;  // peer closed
    if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
    if (c.pending.empty()) c.request_started = Clock::now();
    c.pending.insert(c.pending.end(), buf.begin(), buf.begin() + n);
    // Modbus TCP framing: MBAP header (transaction id, protocol id 0, length of
    // what follows: unit id + PDU), so a request's size is known after 6 bytes.
    constexpr std::size_t kMbap = 6;
    while (c.pending.size() >= kMbap) {
      const unsigned protocol = (c.pending[2] << 8) | c.pending[3];
      const std::size_t follows = (static_cast<std::size_t>(c.pending[4]) << 8) | c.pending[5];
      if (protocol != 0 || follows < 2 || kMbap + follows > MODBUS_TCP_MAX_ADU_LENGTH) {
        spdlog::warn("simulated UR Modbus server on port {}: dropping {}: malformed request header", port, c.peer);
        return false;
      }
      const std::size_t frame = kMbap + follows;
      if (c.pending.size() < frame) break;
      if (!stalled()) {  // a stalled server reads requests and never answers them
        const auto reply = reply_to(c.pending.data(), static_cast<int>(frame));
        if (!reply.empty()) {
          // Never block on a client: an answer is at most 260 bytes, so a socket
          // that cannot take it whole has dozens of answers unread.
          const ssize_t sent = ::send(c.fd, reply.data(), reply.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
          if (sent != static_cast<ssize_t>(reply.size())) {
            spdlog::warn("simulated UR Modbus server on port {}: dropping {}: it does not read its answers ({})", port,
                         c.peer, sent < 0 ? errno_text(errno) : "send buffer full");
            return false;
          }
          answered.fetch_add(1);
        }
      }
      c.pending.erase(c.pending.begin(), c.pending.begin() + static_cast<std::ptrdiff_t>(frame));
      // Bytes of a pipelined next request: its clock starts now.
      if (!c.pending.empty()) c.request_started = Clock::now();
    }
    return true;
  }

  void run() {
    std::vector<Client> clients;
    auto close_all = [&] {
      for (const Client& c : clients) ::close(c.fd);
      clients.clear();
      clients_open.store(0);
    };
    while (!stopping.load()) {
      fd_set readable;
      FD_ZERO(&readable);
      FD_SET(listen_fd, &readable);
      FD_SET(wake_read, &readable);
      int max_fd = std::max(listen_fd, wake_read);
      // Wake up for the earliest deadline of a request still incomplete.
      std::optional<Clock::time_point> deadline;
      for (const Client& c : clients) {
        FD_SET(c.fd, &readable);
        max_fd = std::max(max_fd, c.fd);
        if (!c.pending.empty()) {
          const auto due = c.request_started + request_timeout();
          if (!deadline || due < *deadline) deadline = due;
        }
      }
      timeval tv{};
      if (deadline) {
        const auto left = std::max(Clock::duration::zero(), *deadline - Clock::now());
        const auto us = std::chrono::duration_cast<std::chrono::microseconds>(left).count() + 1;
        tv.tv_sec = static_cast<time_t>(us / 1000000);
        tv.tv_usec = static_cast<suseconds_t>(us % 1000000);
      }
      if (::select(max_fd + 1, &readable, nullptr, nullptr, deadline ? &tv : nullptr) < 0) {
        if (errno == EINTR) continue;
        spdlog::error("simulated UR Modbus server on port {}: select failed: {}; server stops", port,
                      errno_text(errno));
        break;
      }
      if (FD_ISSET(wake_read, &readable)) {
        char buf[64];
        while (::read(wake_read, buf, sizeof buf) > 0) {
        }
      }
      if (stopping.load()) break;
      {
        std::unique_lock lock(control_mu);
        if (drop_done != drop_requested) {
          close_all();
          drop_done = drop_requested;
          lock.unlock();
          control_cv.notify_all();
          continue;  // the fd sets refer to closed sockets
        }
      }
      // The listener is non-blocking: take every pending connection now.
      for (bool more = FD_ISSET(listen_fd, &readable); more;) {
        const int fd = ::accept4(listen_fd, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
        more = fd >= 0;
        if (more) {
          if (static_cast<int>(clients.size()) >= options.max_clients || fd >= FD_SETSIZE) {
            spdlog::warn("simulated UR Modbus server on port {}: refusing client beyond {} connections", port,
                         options.max_clients);
            ::close(fd);
          } else {
            const int one = 1;
            ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
            clients.push_back(Client{fd, peer_of(fd), {}, {}});
            clients_open.store(static_cast<int>(clients.size()));
          }
        }
      }
      std::vector<Client> still_open;
      still_open.reserve(clients.size());
      const auto now = Clock::now();
      for (Client& c : clients) {
        bool keep = !FD_ISSET(c.fd, &readable) || serve(c);
        if (keep && !c.pending.empty() && now - c.request_started >= request_timeout()) {
          // Without this, a client sending one byte at a time would keep a
          // connection slot (and, with a blocking read, the whole loop) forever.
          spdlog::warn("simulated UR Modbus server on port {}: dropping {}: request still incomplete after {} s", port,
                       c.peer, options.request_timeout_s);
          keep = false;
        }
        if (keep) {
          still_open.push_back(std::move(c));
        } else {
          ::close(c.fd);
        }
      }
      clients.swap(still_open);
      clients_open.store(static_cast<int>(clients.size()));
    }
    close_all();
    {
      std::lock_guard lock(control_mu);
      loop_exited = true;
    }
    control_cv.notify_all();
  }
};

UrModbusServer::UrModbusServer(ModbusServerOptions options) : impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  s.options = std::move(options);
  const std::string where = fmt::format("{}:{}", s.options.bind_address, s.options.port);
  if (s.options.port < 0 || s.options.port > 65535 || s.options.max_clients < 1) {
    throw InputError(fmt::format("simulated UR Modbus server {}: port must be 0..65535 and max_clients >= 1 (got {})",
                                 where, s.options.max_clients));
  }
  if (!(s.options.request_timeout_s > 0) || !std::isfinite(s.options.request_timeout_s)) {
    throw InputError(fmt::format("simulated UR Modbus server {}: request_timeout_s must be > 0 (got {})", where,
                                 s.options.request_timeout_s));
  }

  // Our own listening socket rather than modbus_tcp_listen(), so port 0 (an
  // ephemeral port, read back with getsockname) works and the fd is CLOEXEC.
  s.listen_fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (s.listen_fd < 0) throw LinkError(fmt::format("simulated UR Modbus server {}: socket: {}", where, errno_text(errno)));
  const int one = 1;
  ::setsockopt(s.listen_fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(s.options.port));
  if (::inet_pton(AF_INET, s.options.bind_address.c_str(), &addr.sin_addr) != 1) {
    throw InputError(fmt::format("simulated UR Modbus server {}: '{}' is not an IPv4 address", where,
                                 s.options.bind_address));
  }
  if (::bind(s.listen_fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    throw LinkError(fmt::format("simulated UR Modbus server {}: bind: {}", where, errno_text(errno)));
  }
  if (::listen(s.listen_fd, s.options.max_clients) != 0) {
    throw LinkError(fmt::format("simulated UR Modbus server {}: listen: {}", where, errno_text(errno)));
  }
  socklen_t len = sizeof addr;
  if (::getsockname(s.listen_fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) {
    throw LinkError(fmt::format("simulated UR Modbus server {}: getsockname: {}", where, errno_text(errno)));
  }
  s.port = ntohs(addr.sin_port);

  int pipe_fds[2];
  if (::pipe2(pipe_fds, O_CLOEXEC | O_NONBLOCK) != 0) {
    throw LinkError(fmt::format("simulated UR Modbus server {}: pipe: {}", where, errno_text(errno)));
  }
  s.wake_read = pipe_fds[0];
  s.wake_write = pipe_fds[1];
  int pair[2];
  if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0, pair) != 0) {
    throw LinkError(fmt::format("simulated UR Modbus server {}: socketpair: {}", where, errno_text(errno)));
  }
  s.reply_in = pair[0];
  s.reply_out = pair[1];

  s.ctx = modbus_new_tcp(s.options.bind_address.c_str(), s.port);
  s.mapping = modbus_mapping_new_start_address(0, 0, 0, 0, 0, kRegisterCount, 0, 0);
  if (!s.ctx || !s.mapping) {
    throw LinkError(fmt::format("simulated UR Modbus server {}: libmodbus setup: {}", where, modbus_strerror(errno)));
  }
  // libmodbus writes its replies to a local socket pair, never to a client (see reply_to).
  modbus_set_socket(s.ctx, s.reply_in);
  // libmodbus sleeps this long before answering some malformed requests (to let
  // a serial line settle): nothing to settle here, and the loop must not sleep.
  modbus_set_response_timeout(s.ctx, 0, 1000);

  set_robot_state(modbus::UrRobotState{});
  s.thread = std::thread([&s] { s.run(); });
}

UrModbusServer::~UrModbusServer() { stop(); }

int UrModbusServer::port() const noexcept { return impl_->port; }

void UrModbusServer::stop() noexcept {
  Impl& s = *impl_;
  s.stopping.store(true);
  if (s.thread.joinable()) {
    s.wake();
    s.thread.join();
  }
  // Closed only after the join: the loop selects on it until then.
  if (s.listen_fd >= 0) {
    ::close(s.listen_fd);
    s.listen_fd = -1;
  }
}

void UrModbusServer::set_robot_state(const modbus::UrRobotState& st) {
  using namespace modbus;
  // Encode everything first so a value that does not fit changes nothing.
  const auto tcp = registers_from_tcp_pose(st.tcp_pose);
  const auto joints = registers_from_joint_positions(st.q_rad);
  std::lock_guard lock(impl_->mu);
  std::uint16_t* r = impl_->mapping->tab_registers;
  r[kUrControllerVersionMajor] = st.controller_version_major;
  r[kUrControllerVersionMinor] = st.controller_version_minor;
  r[kUrRobotMode] = register_from_int16(static_cast<std::int16_t>(st.robot_mode));
  r[kUrIsPowerOnRobot] = st.power_on ? 1 : 0;
  r[kUrIsProtectiveStopped] = st.protective_stopped ? 1 : 0;
  r[kUrIsEmergencyStopped] = st.emergency_stopped ? 1 : 0;
  r[kUrIsTeachButtonPressed] = 0;
  r[kUrIsPowerButtonPressed] = 0;
  r[kUrIsSafetySignalStop] = st.safety_signal_stop ? 1 : 0;
  r[kUrSafetyMode] = register_from_int16(static_cast<std::int16_t>(st.safety_mode));
  for (std::size_t i = 0; i < 6; ++i) {
    r[kUrJointAngleFirst + static_cast<int>(i)] = joints.angle_mrad[i];
    r[kUrJointRevolutionFirst + static_cast<int>(i)] = joints.revolutions[i];
    r[regs::kMbTcpPoseFirst + static_cast<int>(i)] = tcp[i];
  }
}

std::uint16_t UrModbusServer::read_general_purpose(int reg) const {
  check_general_purpose(reg, 1);
  std::lock_guard lock(impl_->mu);
  return impl_->mapping->tab_registers[reg];
}

std::vector<std::uint16_t> UrModbusServer::read_general_purpose(int first_reg, int count) const {
  check_general_purpose(first_reg, count);
  std::lock_guard lock(impl_->mu);
  const std::uint16_t* r = impl_->mapping->tab_registers + first_reg;
  return {r, r + count};
}

void UrModbusServer::write_general_purpose(int reg, std::uint16_t value) {
  check_general_purpose(reg, 1);
  std::lock_guard lock(impl_->mu);
  impl_->mapping->tab_registers[reg] = value;
}

void UrModbusServer::write_general_purpose(int first_reg, const std::vector<std::uint16_t>& values) {
  check_general_purpose(first_reg, static_cast<int>(values.size()));
  std::lock_guard lock(impl_->mu);
  std::copy(values.begin(), values.end(), impl_->mapping->tab_registers + first_reg);
}

std::uint16_t UrModbusServer::read_register(int reg) const {
  if (reg < 0 || reg >= kRegisterCount) {
    throw InputError(fmt::format("simulated UR Modbus server: register {} is outside 0..{}", reg, kRegisterCount - 1));
  }
  std::lock_guard lock(impl_->mu);
  return impl_->mapping->tab_registers[reg];
}

void UrModbusServer::drop_all_connections() {
  Impl& s = *impl_;
  std::unique_lock lock(s.control_mu);
  if (s.loop_exited || !s.thread.joinable()) return;  // nothing is connected to a stopped server
  const std::uint64_t ticket = ++s.drop_requested;
  s.wake();
  s.control_cv.wait(lock, [&] { return s.drop_done >= ticket || s.loop_exited; });
}

void UrModbusServer::stall_for(std::chrono::milliseconds duration) {
  impl_->stall_until.store((Clock::now() + duration).time_since_epoch().count());
}

void UrModbusServer::set_word_by_word_writes(std::optional<std::chrono::microseconds> gap) {
  impl_->word_gap_ns.store(gap ? std::chrono::duration_cast<std::chrono::nanoseconds>(*gap).count() : -1);
}

int UrModbusServer::connection_count() const { return impl_->clients_open.load(); }

std::uint64_t UrModbusServer::requests_answered() const { return impl_->answered.load(); }

}  // namespace softpick
