// The network thread accepts (allow-list, client bound), sends the models, reads commands (pairing first), finishes
// what the sockets did not take and drops stalled clients. Updates go through a bounded per-client queue (latest
// wins) on non-blocking sockets, with the UDP datagrams; publish() distributes them itself when it gets the client
// table's lock at once, else it hands them to the network thread (a mutex and an eventfd write).
#include "streaming/server.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>

#include "base/error.h"
#include "base/log.h"
#include "base/time.h"
#include "streaming/command.h"
#include "streaming/datagram.h"
#include "streaming/igtl_codec.h"

namespace hipnav::streaming {
namespace {

constexpr std::size_t kMaxPendingUpdates = 4;   // between publish and the network thread
constexpr std::size_t kMaxQueuedCommands = 32;  // between the network thread and the loop
constexpr std::size_t kMaxQueuedReplies = 64;   // per client, replies and notices

std::string systemError(const std::string& what) { return what + ": " + std::strerror(errno); }

std::optional<in_addr> parseIpv4(const std::string& text) {
  in_addr a{};
  if (inet_pton(AF_INET, text.c_str(), &a) != 1) return std::nullopt;
  return a;
}

std::string addressText(const sockaddr_in& a) {
  char text[INET_ADDRSTRLEN] = {};
  inet_ntop(AF_INET, &a.sin_addr, text, sizeof text);
  return std::string(text) + ":" + std::to_string(ntohs(a.sin_port));
}

bool isLoopback(const in_addr& a) { return (ntohl(a.s_addr) >> 24) == 127; }

// "HOST:PORT" to an IPv4 address; throws InvalidInput.
sockaddr_in resolveDestination(const std::string& text) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == text.size())
    throw InvalidInput("--udp: '" + text + "' is not HOST:PORT");
  const std::string host = text.substr(0, colon), port_text = text.substr(colon + 1);
  char* end = nullptr;
  const long port = std::strtol(port_text.c_str(), &end, 10);
  if (*end != '\0' || port < 1 || port > 65535) throw InvalidInput("--udp: '" + text + "': port must be 1..65535");
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* found = nullptr;
  if (getaddrinfo(host.c_str(), nullptr, &hints, &found) != 0 || !found)
    throw InvalidInput("--udp: cannot resolve '" + host + "'");
  sockaddr_in a{};
  std::memcpy(&a, found->ai_addr, sizeof a);
  freeaddrinfo(found);
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  return a;
}

// The client table's lock: priority inheritance, so that a SCHED_FIFO network thread waiting for a publish() on a
// normal thread is not held up behind whatever preempts that thread. Lockable for the std lock types.
class InheritingMutex {
 public:
  InheritingMutex() {
    pthread_mutexattr_t attributes;
    pthread_mutexattr_init(&attributes);
    pthread_mutexattr_setprotocol(&attributes, PTHREAD_PRIO_INHERIT);
    pthread_mutex_init(&mutex_, &attributes);
    pthread_mutexattr_destroy(&attributes);
  }
  ~InheritingMutex() { pthread_mutex_destroy(&mutex_); }
  InheritingMutex(const InheritingMutex&) = delete;
  InheritingMutex& operator=(const InheritingMutex&) = delete;
  void lock() { pthread_mutex_lock(&mutex_); }
  bool try_lock() { return pthread_mutex_trylock(&mutex_) == 0; }
  void unlock() { pthread_mutex_unlock(&mutex_); }

 private:
  pthread_mutex_t mutex_;
};

struct Chunk {
  std::shared_ptr<const Bytes> bytes;
  bool is_update = false;
  TimePoint published{};  // updates: when publish() was called
};

struct Client {
  std::uint64_t id = 0;
  int fd = -1;
  std::string address;
  std::uint32_t ip = 0;  // network order
  MessageReader reader;
  std::deque<Chunk> queue;
  std::size_t offset = 0;  // into queue.front()
  std::size_t queued_updates = 0;
  std::size_t queued_bytes = 0;
  TimePoint last_progress;
  bool paired = false;
  int wrong_codes = 0;
  int rejected = 0;      // malformed messages and invalid commands
  bool closing = false;  // no more input is read; closed at the end of this turn
  std::string closing_why;
  TimePoint log_window{};  // rate limit of the warnings about this client's input
  int logs_in_window = 0;
  int logs_suppressed = 0;
  std::uint64_t updates_sent = 0;
  std::uint64_t updates_skipped = 0;
  IgtlFraming framing = IgtlFraming::v1;  // what it is answered in: the protocol it speaks (or the server's)
};

}  // namespace

void ServerOptions::validate() const {
  const auto bind = parseIpv4(bind_address);
  if (!bind) throw InvalidInput("--bind: '" + bind_address + "' is not an IPv4 address");
  if (port < 0 || port > 65535) throw InvalidInput("--port: " + std::to_string(port) + " is not 0..65535");
  for (const std::string& a : allow)
    if (!parseIpv4(a)) throw InvalidInput("--allow: '" + a + "' is not an IPv4 address");
  if (!isLoopback(*bind) && allow.empty())
    throw InvalidInput("--bind " + bind_address + " reaches other machines: give the headsets' addresses with --allow");
  if (max_clients < 1 || max_clients > 64) throw InvalidInput("--max-clients: must be 1..64");
  if (!pairing_code.empty() &&
      (pairing_code.size() < 4 || pairing_code.size() > 32 ||
       !std::all_of(pairing_code.begin(), pairing_code.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)); })))
    throw InvalidInput("--pairing-code: 4 to 32 letters or digits");
  if (!(pairing_backoff_s >= 0)) throw InvalidInput("pairing_backoff_s must not be negative");
  if (max_rejected_messages < 1) throw InvalidInput("max_rejected_messages must be at least 1");
  if (socket_notsent_lowat_bytes < 0) throw InvalidInput("socket_notsent_lowat_bytes must not be negative");
  if (!(stall_timeout_s > 0)) throw InvalidInput("stall_timeout_s must be positive");
  if (max_message_bytes < 64) throw InvalidInput("max_message_bytes must be at least 64");
  if (socket_send_buffer_bytes < 0) throw InvalidInput("socket_send_buffer_bytes must not be negative");
  if (openigtlink_version != 0 && openigtlink_version != 1 && openigtlink_version != 3)
    throw InvalidInput("--openigtlink-version: " + std::to_string(openigtlink_version) + " is not auto, 1 or 3");
  for (const std::string& d : udp_destinations) resolveDestination(d);
}

std::string replyJson(const std::string& command, bool accepted, const std::string& message) {
  return nlohmann::json{{"command", command}, {"accepted", accepted}, {"message", message}}.dump(
      -1, ' ', false, nlohmann::json::error_handler_t::replace);
}

struct Server::Impl {
  ServerOptions options;
  int listen_fd = -1;
  int wake_fd = -1;
  int udp_fd = -1;
  int port = 0;
  std::string code;
  std::vector<sockaddr_in> udp_destinations;
  std::vector<in_addr> allowed;
  std::shared_ptr<const Bytes> models[2];  // POLYDATA femur + arrow, in each framing
  std::thread thread;
  std::atomic<bool> running{true};
  std::atomic<bool> failed{false};
  std::string failure;  // under mutex

  // Shared with the loop.
  mutable std::mutex mutex;
  std::deque<std::pair<StreamUpdate, TimePoint>> pending;
  std::deque<double> send_latencies_ms;
  std::vector<ServerCommand> commands;
  std::vector<std::pair<std::uint64_t, std::string>> replies;  // client id, STRING text
  ServerStats stats;
  std::vector<ClientInfo> client_infos;
  std::uint64_t sequence = 0;

  // The network thread's turn, and publish() when it gets this lock at once (try_lock: it never waits for a turn).
  // Lock order: clients_mutex, then mutex.
  InheritingMutex clients_mutex;
  std::map<std::uint64_t, Client> clients;
  std::uint64_t last_distributed = 0;  // sequence: an update handed over late never follows a newer one
  std::uint64_t next_client_id = 1;
  std::optional<std::uint64_t> paired_id;
  std::map<std::uint32_t, TimePoint> backoff_until;  // IPv4 address (network order) -> refused until
  TimePoint accept_paused_until{};                   // after an accept error such as EMFILE

  void wake() const {
    const std::uint64_t one = 1;
    [[maybe_unused]] const ssize_t n = ::write(wake_fd, &one, sizeof one);  // non-blocking; a full counter still wakes
  }

  void count(std::uint64_t ServerStats::*field) {
    std::lock_guard lock(mutex);
    ++(stats.*field);
  }

  void enqueue(Client& c, std::shared_ptr<const Bytes> bytes, bool is_update, TimePoint published = {}) {
    c.queued_bytes += bytes->size();
    if (is_update) ++c.queued_updates;
    c.queue.push_back({std::move(bytes), is_update, published});
  }

  void notice(Client& c, const std::string& device, const std::string& text) {
    if (c.queue.size() - c.queued_updates >= kMaxQueuedReplies) return;
    enqueue(c, std::make_shared<const Bytes>(encodeStringMessage(device, text, 0, c.framing)), false);
  }

  void answer(Client& c, const std::string& command, bool accepted, const std::string& message) {
    if (!accepted) count(&ServerStats::commands_refused);
    notice(c, kReplyName, replyJson(command, accepted, message));
  }

  // At most 3 warnings per client and second; the rest are counted and summarised in the next window.
  void warnAbout(Client& c, const std::string& text, TimePoint now) {
    if (now - c.log_window >= std::chrono::seconds(1)) {
      if (c.logs_suppressed > 0)
        log::warning("streaming: " + std::to_string(c.logs_suppressed) + " more warnings about " + c.address + " not logged");
      c.log_window = now;
      c.logs_in_window = 0;
      c.logs_suppressed = 0;
    }
    if (c.logs_in_window >= 3) {
      ++c.logs_suppressed;
      return;
    }
    ++c.logs_in_window;
    log::warning(text);
  }

  void startClosing(Client& c, const std::string& why) {
    c.closing = true;
    c.closing_why = why;
  }

  // A malformed message or an invalid command: too many close the connection.
  void rejectedInput(Client& c) {
    if (++c.rejected >= options.max_rejected_messages && !c.closing)
      startClosing(c, std::to_string(c.rejected) + " rejected messages");
  }

  void close(Client& c, const std::string& why) {
    if (c.logs_suppressed > 0)
      log::warning("streaming: " + std::to_string(c.logs_suppressed) + " more warnings about " + c.address + " not logged");
    log::info("streaming: client " + c.address + " disconnected (" + why + ")");
    ::close(c.fd);
    c.fd = -1;
    if (paired_id == c.id) paired_id.reset();
  }

  // Writes what the socket takes now; false when the connection failed.
  bool flush(Client& c, TimePoint now) {
    while (!c.queue.empty()) {
      const Chunk& chunk = c.queue.front();
      const ssize_t n = ::send(c.fd, chunk.bytes->data() + c.offset, chunk.bytes->size() - c.offset, MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK) return true;
        if (errno == EINTR) continue;
        return false;
      }
      c.last_progress = now;
      c.offset += static_cast<std::size_t>(n);
      c.queued_bytes -= static_cast<std::size_t>(n);
      if (c.offset == chunk.bytes->size()) {
        if (chunk.is_update) {
          --c.queued_updates;
          ++c.updates_sent;
          const double ms = toMilliseconds(Clock::now() - chunk.published);
          std::lock_guard lock(mutex);
          if (send_latencies_ms.size() >= 100000) send_latencies_ms.pop_front();
          send_latencies_ms.push_back(ms);
        }
        c.queue.pop_front();
        c.offset = 0;
      }
    }
    return true;
  }

  void accept(TimePoint now) {
    for (;;) {
      sockaddr_in peer{};
      socklen_t len = sizeof peer;
      const int fd = ::accept4(listen_fd, reinterpret_cast<sockaddr*>(&peer), &len, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (fd < 0) {
        if (errno == EINTR || errno == ECONNABORTED) continue;
        if (errno != EAGAIN && errno != EWOULDBLOCK) {
          // EMFILE, ENFILE, ENOBUFS, ENOMEM: the connection stays in the backlog; retrying at once would spin.
          log::warning(systemError("streaming: accept (retrying in 50 ms)"));
          accept_paused_until = now + std::chrono::milliseconds(50);
        }
        return;
      }
      const std::string address = addressText(peer);
      const bool allowed_address =
          allowed.empty() ? isLoopback(peer.sin_addr)
                          : std::any_of(allowed.begin(), allowed.end(), [&](const in_addr& a) { return a.s_addr == peer.sin_addr.s_addr; });
      std::string refusal;
      const auto backoff = backoff_until.find(peer.sin_addr.s_addr);
      if (backoff != backoff_until.end() && now >= backoff->second) backoff_until.erase(backoff);
      if (!allowed_address) refusal = "not on the allow-list";
      else if (backoff != backoff_until.end() && now < backoff->second)
        refusal = "too many wrong pairing codes from this address: wait " +
                  std::to_string(static_cast<int>(std::ceil(toSeconds(backoff->second - now)))) + " s";
      else if (static_cast<int>(clients.size()) >= options.max_clients)
        refusal = "already " + std::to_string(options.max_clients) + " clients (--max-clients)";
      if (!refusal.empty()) {
        log::warning("streaming: refused " + address + ": " + refusal);
        count(&ServerStats::clients_refused);
        // Best effort: say why, then close (never waits).
        const Bytes why = encodeStringMessage(kReplyName, replyJson("connect", false, refusal), 0);
        [[maybe_unused]] const ssize_t n = ::send(fd, why.data(), why.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
        ::close(fd);
        continue;
      }
      const int one = 1;
      setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
      if (options.socket_send_buffer_bytes > 0)
        setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &options.socket_send_buffer_bytes, sizeof options.socket_send_buffer_bytes);
      if (options.socket_notsent_lowat_bytes > 0)
        setsockopt(fd, IPPROTO_TCP, TCP_NOTSENT_LOWAT, &options.socket_notsent_lowat_bytes,
                   sizeof options.socket_notsent_lowat_bytes);
      Client c;
      c.ip = peer.sin_addr.s_addr;
      c.id = next_client_id++;
      c.fd = fd;
      c.address = address;
      c.reader = MessageReader(ReaderLimits{.max_body_bytes = options.max_message_bytes, .max_string_bytes = kMaxCommandBytes * 4});
      c.last_progress = now;
      if (options.openigtlink_version == 3) c.framing = IgtlFraming::v3;
      if (const auto& m = models[static_cast<int>(c.framing)]) enqueue(c, m, false);
      notice(c, kReplyName,
             replyJson("connect", true, "hipnav streaming protocol 1; watching; send 'pair CODE' to command"));
      log::info("streaming: client " + address + " connected");
      count(&ServerStats::clients_accepted);
      clients.emplace(c.id, std::move(c));
    }
  }

  void handleMessage(Client& c, const IgtlMessage& m, TimePoint now) {
    // A client that speaks protocol 3 is answered in it from this message on (auto).
    if (m.header_version == 2 && c.framing == IgtlFraming::v1 && options.openigtlink_version == 0) {
      c.framing = IgtlFraming::v3;
      log::info("streaming: " + c.address + " speaks OpenIGTLink protocol 3: answered in it");
    }
    if (m.type != "STRING" || !m.text) {
      log::debug("streaming: ignored " + m.type + " from " + c.address);
      return;
    }
    const ParsedCommand parsed = parseCommand(*m.text);
    const std::string shown = m.text->substr(0, kMaxCommandBytes);
    switch (parsed.kind) {
      case ParsedCommand::Kind::invalid:
        answer(c, shown, false, parsed.error);
        rejectedInput(c);
        return;
      case ParsedCommand::Kind::pair:
        if (c.paired) return answer(c, "pair", true, "already paired");
        if (parsed.text != code) {
          ++c.wrong_codes;
          warnAbout(c, "streaming: wrong pairing code from " + c.address, now);
          answer(c, "pair", false, "wrong pairing code");
          if (c.wrong_codes >= options.max_pairing_attempts) {
            // Nothing more from this connection is read, and the address waits before it may try again.
            startClosing(c, "too many wrong pairing codes");
            if (options.pairing_backoff_s > 0) {
              std::erase_if(backoff_until, [&](const auto& entry) { return entry.second <= now; });  // stays small
              backoff_until[c.ip] = now + fromMilliseconds(options.pairing_backoff_s * 1000);
            }
          }
          return;
        }
        if (paired_id) return answer(c, "pair", false, "another headset is paired");
        c.paired = true;
        paired_id = c.id;
        log::info("streaming: " + c.address + " paired");
        return answer(c, "pair", true, "paired: commands accepted");
      case ParsedCommand::Kind::workflow:
        if (!c.paired) return answer(c, parsed.text, false, "not paired: send 'pair CODE' first (watching only)");
        {
          std::lock_guard lock(mutex);
          if (commands.size() >= kMaxQueuedCommands) {
            ++stats.commands_refused;
          } else {
            commands.push_back({c.id, parsed.text});
            return;
          }
        }
        return notice(c, kReplyName, replyJson(parsed.text, false, "busy: too many commands waiting"));
    }
  }

  void read(Client& c, TimePoint now) {
    if (c.closing) return;
    std::uint8_t buffer[4096];
    // At most 16 reads per client per turn: a flooding client cannot hold the thread from the others.
    for (int turn = 0; turn < 16; ++turn) {
      const ssize_t n = ::recv(c.fd, buffer, sizeof buffer, MSG_DONTWAIT);
      if (n == 0) return close(c, "closed by the client");
      if (n < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK) return;
        if (errno == EINTR) continue;
        return close(c, systemError("receive"));
      }
      c.reader.feed(buffer, static_cast<std::size_t>(n));
      for (;;) {
        ReadResult r = c.reader.next();
        if (r.status == ReadStatus::need_more) break;
        if (r.status == ReadStatus::message) {
          handleMessage(c, r.message, now);
        } else {
          count(&ServerStats::messages_rejected);
          warnAbout(c, "streaming: from " + c.address + ": " + r.error, now);
          if (r.status != ReadStatus::rejected) return close(c, r.error);
          answer(c, "message", false, r.error);
          rejectedInput(c);
        }
        if (c.closing) return;  // the rest of the input is not looked at
      }
      if (c.closing) return;
    }
  }

  // Queues the update for every client and writes what the sockets take. True when the network thread must look
  // again: a client's queue it polls without POLLOUT now waits, or a client is to be closed.
  bool distribute(const StreamUpdate& u, TimePoint published, TimePoint now) {
    if (u.sequence <= last_distributed) return false;
    last_distributed = u.sequence;
    bool network_thread_needed = false;
    std::shared_ptr<const Bytes> encoded[2];  // each framing made once, when a client needs it
    for (auto& [id, c] : clients) {
      if (c.fd < 0 || c.closing) continue;
      std::shared_ptr<const Bytes>& bytes = encoded[static_cast<int>(c.framing)];
      if (!bytes) bytes = std::make_shared<const Bytes>(encodeUpdateMessages(u, c.framing));
      const bool was_idle = c.queue.empty();
      // Latest wins: an update not yet started is replaced (the one being written, models and replies stay).
      for (auto it = c.queue.begin(); it != c.queue.end();) {
        if (it->is_update && !(it == c.queue.begin() && c.offset > 0)) {
          c.queued_bytes -= it->bytes->size();
          --c.queued_updates;
          ++c.updates_skipped;
          it = c.queue.erase(it);
        } else {
          ++it;
        }
      }
      enqueue(c, bytes, true, published);
      if (!flush(c, now)) startClosing(c, systemError("send"));
      network_thread_needed |= c.closing || (was_idle && !c.queue.empty());
    }
    if (udp_fd >= 0) {
      const Datagram d = encodeDatagram(u);
      for (const sockaddr_in& to : udp_destinations) {
        const ssize_t n = ::sendto(udp_fd, d.data(), d.size(), MSG_DONTWAIT, reinterpret_cast<const sockaddr*>(&to), sizeof to);
        count(n == static_cast<ssize_t>(d.size()) ? &ServerStats::datagrams_sent : &ServerStats::datagram_errors);
      }
    }
    return network_thread_needed;
  }

  // publish(): sends now when the network thread is not in a turn; else hands the update over. False: dropped
  // (the server stopped or failed, or memory ran out).
  bool publish(StreamUpdate update, TimePoint published) {
    if (options.send_on_publish) {
      std::unique_lock clients_lock(clients_mutex, std::try_to_lock);
      if (clients_lock.owns_lock()) {
        if (!running.load() || failed.load()) return false;
        bool network_thread_needed = false;
        try {
          for (const auto& [u, when] : takePending()) network_thread_needed |= distribute(u, when, published);
          network_thread_needed |= distribute(update, published, published);
          snapshotClients();
        } catch (const std::exception& e) {  // no exception reaches the tracking loop (DESIGN.md)
          log::error(std::string("streaming: an update could not be sent: ") + e.what());
          return false;
        }
        clients_lock.unlock();
        if (network_thread_needed) wake();
        return true;
      }
    }
    {
      std::lock_guard lock(mutex);
      if (!running.load()) return false;  // stop() clears it under this lock: nothing is queued after the thread
      if (pending.size() >= kMaxPendingUpdates) pending.pop_front();
      pending.emplace_back(std::move(update), published);
    }
    wake();
    return true;
  }

  std::deque<std::pair<StreamUpdate, TimePoint>> takePending() {
    std::deque<std::pair<StreamUpdate, TimePoint>> updates;
    std::lock_guard lock(mutex);
    updates.swap(pending);
    return updates;
  }

  // For Server::clients(); under clients_mutex.
  void snapshotClients() {
    std::vector<ClientInfo> infos;
    for (const auto& [id, c] : clients)
      infos.push_back({c.id, c.address, c.paired, c.updates_sent, c.updates_skipped, c.queued_bytes, c.framing == IgtlFraming::v3 ? 3 : 1});
    std::lock_guard lock(mutex);
    client_infos = std::move(infos);
  }

  void run() {
    std::vector<pollfd> fds;
    std::vector<std::uint64_t> ids;
    while (running.load()) {
      fds.clear();
      ids.clear();
      fds.push_back({wake_fd, POLLIN, 0});
      fds.push_back({listen_fd, static_cast<short>(Clock::now() < accept_paused_until ? 0 : POLLIN), 0});
      {
        std::lock_guard clients_lock(clients_mutex);
        for (auto& [id, c] : clients) {
          fds.push_back({c.fd, static_cast<short>(POLLIN | (c.queue.empty() ? 0 : POLLOUT)), 0});
          ids.push_back(id);
        }
      }
      if (::poll(fds.data(), fds.size(), 50) < 0 && errno != EINTR) throw Error(systemError("poll"));
      std::lock_guard clients_lock(clients_mutex);
      const TimePoint now = Clock::now();
      if (fds[0].revents & POLLIN) {
        std::uint64_t value;
        [[maybe_unused]] const ssize_t n = ::read(wake_fd, &value, sizeof value);
      }
      if (fds[1].revents & POLLIN) accept(now);
      for (std::size_t i = 0; i < ids.size(); ++i) {
        const auto it = clients.find(ids[i]);  // only this thread erases clients: still there
        if (it->second.fd >= 0 && (fds[i + 2].revents & (POLLIN | POLLHUP | POLLERR))) read(it->second, now);
      }
      // Updates handed over and replies from the loop.
      std::vector<std::pair<std::uint64_t, std::string>> answers;
      {
        std::lock_guard lock(mutex);
        answers.swap(replies);
      }
      for (const auto& [u, published] : takePending()) distribute(u, published, now);
      for (const auto& [id, text] : answers)
        if (auto it = clients.find(id); it != clients.end() && it->second.fd >= 0) notice(it->second, kReplyName, text);
      // Write, drop the stalled and the failed.
      for (auto it = clients.begin(); it != clients.end();) {
        Client& c = it->second;
        if (c.fd >= 0 && c.closing) {
          flush(c, now);  // one try, so that the reason may reach it; never waits for the queue
          close(c, c.closing_why);
        } else if (c.fd >= 0 && !c.queue.empty()) {
          if (!flush(c, now)) close(c, systemError("send"));
          else if (!c.queue.empty() && toSeconds(now - c.last_progress) > options.stall_timeout_s) {
            log::warning("streaming: " + c.address + " took nothing for " + std::to_string(options.stall_timeout_s) +
                         " s: dropped");
            count(&ServerStats::clients_dropped);
            close(c, "stalled");
          }
        } else {
          c.last_progress = now;
        }
        it = c.fd < 0 ? clients.erase(it) : std::next(it);
      }
      snapshotClients();
    }
    closeAll();
  }

  void closeAll() {
    std::lock_guard clients_lock(clients_mutex);
    for (auto& [id, c] : clients)
      if (c.fd >= 0) ::close(c.fd);
    clients.clear();
    paired_id.reset();
    std::lock_guard lock(mutex);
    client_infos.clear();
  }
};

Server::Server(ServerOptions options) : impl_(std::make_unique<Impl>()) {
  options.validate();
  Impl& s = *impl_;
  s.options = std::move(options);
  for (const std::string& a : s.options.allow) s.allowed.push_back(*parseIpv4(a));
  for (const std::string& d : s.options.udp_destinations) s.udp_destinations.push_back(resolveDestination(d));
  s.code = s.options.pairing_code;
  if (s.code.empty()) {
    std::random_device random;
    s.code = std::to_string(100000 + random() % 900000);
  }
  for (const IgtlFraming framing : {IgtlFraming::v1, IgtlFraming::v3}) {
    Bytes models;
    for (const auto& [name, mesh] : {std::pair{kFemurModelName, &s.options.femur_model}, std::pair{kArrowModelName, &s.options.arrow_model}})
      if (!mesh->triangles.empty()) {
        const Bytes m = encodeMeshMessage(name, *mesh, 0, framing);
        models.insert(models.end(), m.begin(), m.end());
      }
    if (!models.empty()) s.models[static_cast<int>(framing)] = std::make_shared<const Bytes>(std::move(models));
  }

  s.listen_fd = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (s.listen_fd < 0) throw Error(systemError("streaming: socket"));
  const int one = 1;
  setsockopt(s.listen_fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr = *parseIpv4(s.options.bind_address);
  address.sin_port = htons(static_cast<std::uint16_t>(s.options.port));
  if (::bind(s.listen_fd, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0 || ::listen(s.listen_fd, 16) != 0) {
    const std::string why = systemError("cannot listen on " + s.options.bind_address + ":" + std::to_string(s.options.port));
    ::close(s.listen_fd);
    throw Error(why);
  }
  socklen_t len = sizeof address;
  getsockname(s.listen_fd, reinterpret_cast<sockaddr*>(&address), &len);
  s.port = ntohs(address.sin_port);
  s.wake_fd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (s.wake_fd < 0) {
    const std::string why = systemError("streaming: eventfd");
    ::close(s.listen_fd);
    throw Error(why);
  }
  if (!s.udp_destinations.empty()) s.udp_fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  s.thread = std::thread([&s] {
    if (s.options.realtime_network_thread) {
      sched_param param{};
      param.sched_priority = 10;
      if (const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param); e != 0)
        log::warning(std::string("streaming: no real-time priority for the network thread: ") + std::strerror(e));
    }
    // No exception leaves the thread (DESIGN.md): the server stops streaming, says why, and the loop carries on.
    try {
      s.run();
    } catch (const std::exception& e) {
      log::error(std::string("streaming: the network thread stopped: ") + e.what());
      {
        std::lock_guard lock(s.mutex);
        s.failure = e.what();
        s.pending.clear();
      }
      s.failed = true;
      s.closeAll();  // the headsets see the connection end rather than a frozen stream
    }
  });
}

Server::~Server() {
  stop();
  if (impl_ && impl_->wake_fd >= 0) ::close(impl_->wake_fd);  // here, not in stop(): a publish() may still wake()
}

void Server::stop() {
  if (!impl_ || !impl_->thread.joinable()) return;
  {
    std::lock_guard lock(impl_->mutex);  // a publish() handing over sees either the thread running or this
    impl_->running = false;
  }
  impl_->wake();
  impl_->thread.join();
  std::lock_guard clients_lock(impl_->clients_mutex);  // a publish() on another thread may be sending
  for (int* fd : {&impl_->listen_fd, &impl_->udp_fd})
    if (*fd >= 0) {
      ::close(*fd);
      *fd = -1;
    }
}

int Server::port() const { return impl_->port; }
const std::string& Server::pairingCode() const { return impl_->code; }

std::uint64_t Server::publish(StreamUpdate update) {
  const TimePoint published = Clock::now();
  if (impl_->failed || !impl_->running) return 0;
  std::uint64_t sequence = 0;
  {
    std::lock_guard lock(impl_->mutex);
    update.sequence = sequence = ++impl_->sequence;
    ++impl_->stats.updates_published;
  }
  return impl_->publish(std::move(update), published) ? sequence : 0;
}

bool Server::failed() const { return impl_->failed; }

std::string Server::failure() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->failure;
}

std::vector<ServerCommand> Server::takeCommands() {
  std::lock_guard lock(impl_->mutex);
  std::vector<ServerCommand> out;
  out.swap(impl_->commands);
  return out;
}

void Server::reply(const ServerCommand& command, bool accepted, const std::string& message) {
  {
    std::lock_guard lock(impl_->mutex);
    impl_->replies.emplace_back(command.client_id, replyJson(command.text, accepted, message));
  }
  impl_->wake();
}

ServerStats Server::stats() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->stats;
}

std::vector<double> Server::takeSendLatenciesMs() {
  std::lock_guard lock(impl_->mutex);
  std::vector<double> out(impl_->send_latencies_ms.begin(), impl_->send_latencies_ms.end());
  impl_->send_latencies_ms.clear();
  return out;
}

std::vector<ClientInfo> Server::clients() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->client_infos;
}

}  // namespace hipnav::streaming
