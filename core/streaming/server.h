// The OpenIGTLink server the headset connects to, and the UDP datagram sender. Every socket is non-blocking. The
// network thread accepts, reads the commands, finishes partial writes and drops stalled clients; publish() writes
// each update to the sockets itself (no hand-over to another thread on the latency path, except while the network
// thread is in a turn) and the tracking loop carries out the commands of the paired headset.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "model/mesh.h"
#include "streaming/update.h"

namespace hipnav::streaming {

struct ServerOptions {
  std::string bind_address = "127.0.0.1";  // IPv4; another address needs an allow-list
  int port = 18944;                        // 0: any free port (see Server::port)
  // IPv4 addresses of the headsets that may connect. Empty: loopback clients only.
  std::vector<std::string> allow;
  int max_clients = 4;
  std::string pairing_code;  // empty: a random 6-digit code
  int max_pairing_attempts = 5;            // wrong codes before the client is disconnected (without reading more)
  double pairing_backoff_s = 30.0;         // then its address is refused for this long
  int max_rejected_messages = 20;          // malformed messages (bad CRC, bad body, invalid command) before a disconnect
  double stall_timeout_s = 2.0;            // a client that takes no byte for this long while data waits is dropped
  // Latest wins per client: a new update replaces that client's queued, not yet started update (models and replies
  // are kept). The kernel is held to little so that a lagging client gets fresh updates with gaps, not a backlog:
  // SO_SNDBUF (Linux doubles it; 0: the system's) and TCP_NOTSENT_LOWAT (unsent bytes the kernel takes; 0: unset).
  int socket_send_buffer_bytes = 64 * 1024;
  int socket_notsent_lowat_bytes = 8 * 1024;
  std::size_t max_message_bytes = 4096;    // a larger incoming message closes the connection
  std::vector<std::string> udp_destinations;  // "HOST:PORT" (IPv4 or a name that resolves)
  // Run the network thread under SCHED_FIFO (priority 10) so that compiles or trackers on the same cores do not
  // delay its sends; needs CAP_SYS_NICE (else a warning, and the normal scheduler). It blocks in poll and, while a
  // publish() sends, on the client table's lock (priority inheritance).
  bool realtime_network_thread = false;
  // publish() encodes the update and writes what each socket takes at once, on the caller's thread (sends never
  // block, the rest is left to the network thread): 0.3-0.9 ms p99 with 4 loopback clients, whose delivery runs
  // inside each send (streaming_bench), less to remote headsets. False: publish() only queues and wakes the network thread, which
  // puts a thread hand-over on the latency (up to milliseconds on a loaded or virtual machine).
  bool send_on_publish = true;
  // The OpenIGTLink framing each client is answered in: 0 (auto) protocol 1's header version 1 until the client sends
  // a protocol-3 message (header version 2), then protocol 3 with its metadata; 1 or 3: every client in that one.
  int openigtlink_version = 0;
  // Sent as POLYDATA on connect (empty meshes are not sent).
  model::TriangleMesh femur_model;  // femur frame, mm
  model::TriangleMesh arrow_model;  // arrow frame, mm
  // Throws InvalidInput naming the option.
  void validate() const;
};

// A command from the paired headset, for the loop to carry out and answer.
struct ServerCommand {
  std::uint64_t client_id = 0;
  std::string text;
};

struct ClientInfo {
  std::uint64_t id = 0;
  std::string address;  // "a.b.c.d:port"
  bool paired = false;
  std::uint64_t updates_sent = 0;     // queued and written
  std::uint64_t updates_skipped = 0;  // replaced by a newer update before any byte of it was sent
  std::size_t queued_bytes = 0;
  int openigtlink_protocol = 1;  // 1 (header version 1) or 3, what it is answered in
};

struct ServerStats {
  std::uint64_t updates_published = 0;
  std::uint64_t clients_accepted = 0;
  std::uint64_t clients_refused = 0;     // not on the allow-list, over max_clients, or in its pairing backoff
  std::uint64_t clients_dropped = 0;     // stalled
  std::uint64_t messages_rejected = 0;   // malformed, oversized, bad CRC
  std::uint64_t commands_refused = 0;    // unpaired, invalid
  std::uint64_t datagrams_sent = 0;
  std::uint64_t datagram_errors = 0;
};

class Server {
 public:
  // Binds and listens, then starts the network thread. Throws InvalidInput for bad options and Error when the
  // address cannot be bound (with the system's reason).
  explicit Server(ServerOptions options);
  ~Server();  // stops
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  int port() const;  // the bound port (useful with port 0)
  const std::string& pairingCode() const;

  // Sends an update (see ServerOptions::send_on_publish) and returns the sequence number it set. Never blocks on
  // a socket, nor waits for the network thread's turn (only for its short bookkeeping under a mutex): while that
  // thread is busy with its clients, the update is handed to it instead; if it falls behind, the oldest unsent
  // update is replaced. Clients receive updates in sequence order. Returns 0 (and drops the update) once the
  // network thread has failed or the server is stopping. Any thread may call it, not after the destructor began.
  std::uint64_t publish(StreamUpdate update);
  // True once the network thread stopped on an error (its sockets are closed); failure() says why.
  bool failed() const;
  std::string failure() const;
  // Commands from the paired headset since the last call, in arrival order.
  std::vector<ServerCommand> takeCommands();
  // Answers a command: a CommandReply STRING to the client that sent it (if still connected).
  void reply(const ServerCommand& command, bool accepted, const std::string& message);

  ServerStats stats() const;
  std::vector<ClientInfo> clients() const;
  // Milliseconds from publish() to the last byte of that update accepted by a client's socket, one sample per
  // update and client, since the last call (at most the latest 100000). For benchmarks and monitoring.
  std::vector<double> takeSendLatenciesMs();
  void stop();  // idempotent; closes every socket

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The JSON text of a CommandReply STRING.
std::string replyJson(const std::string& command, bool accepted, const std::string& message);

}  // namespace hipnav::streaming
