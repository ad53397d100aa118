// Emulator: one accept thread per port, one sender thread per frame client with a short latest-wins queue (the
// published server drops frames a slow client cannot take the same way: its buffers are bounded).
#include "devices/hl2ss/emulator.h"

#include <algorithm>
#include <deque>
#include <limits>

#include "base/log.h"
#include "devices/hl2ss/bytes.h"

namespace hipnav::devices::hl2ss {
namespace {

constexpr double kPollS = 0.05;        // how often the loops look at their stop token
constexpr double kSendTimeoutS = 2.0;  // a client that takes no bytes for this long is dropped
constexpr std::size_t kClientQueue = 4;

// Remote configuration commands (viewer/hl2ss.py ipc_rc, lines 2317-2341).
constexpr std::uint8_t kGetApplicationVersion = 0x00, kGetUtcOffset = 0x01, kGetCurrentTime = 0x18;

bool isVlc(Port p) { return p == Port::vlc_left_front || p == Port::vlc_left_left || p == Port::vlc_right_front || p == Port::vlc_right_right; }

}  // namespace

struct Emulator::Client {
  net::TcpStream connection;
  bool with_pose = false;
  std::uint8_t divisor = 1;
  std::uint64_t offered = 0;  // frames offered, for the divisor
  std::unique_ptr<VideoEncoder> encoder;  // an H.26x profile's; none for raw
  std::mutex mutex;
  std::condition_variable ready;
  struct Item {
    std::shared_ptr<const std::vector<std::uint8_t>> bytes;
    bool close_after = false;  // a broken packet: the link ends after it
  };
  std::deque<Item> queue;
  bool closed = false;
  void close() {
    {
      std::lock_guard lock(mutex);
      closed = true;
    }
    connection.shutdown();  // wakes a send in progress
    ready.notify_all();
  }
  std::jthread sender;
};

struct Emulator::Stream {
  Port port;
  std::vector<std::uint8_t> calibration;
  std::unique_ptr<net::TcpListener> listener;
  std::vector<std::shared_ptr<Client>> clients;  // under the emulator's mutex
  std::size_t accepted = 0;
  std::uint64_t queued = 0;  // frames queued for a client (one per client)
  StreamFault fault;
  int width = 0, height = 0;      // PV: the resolution served
  bool pv_subsystem = false;      // PV: started by a client (under the emulator's mutex)
};

Emulator::Emulator(EmulatorOptions options) : options_(std::move(options)) {}

Emulator::~Emulator() { stop(); }

void Emulator::addAhat(const AhatCalibration& calibration) {
  auto s = std::make_unique<Stream>();
  s->port = Port::ahat;
  s->calibration = encodeAhatCalibration(calibration);
  streams_[Port::ahat] = std::move(s);
}

void Emulator::addVlc(Port camera, const VlcCalibration& calibration) {
  if (!isVlc(camera)) throw InvalidInput("hl2ss emulator: port " + std::to_string(static_cast<int>(camera)) + " is not a VLC camera's");
  auto s = std::make_unique<Stream>();
  s->port = camera;
  s->calibration = encodeVlcCalibration(calibration);
  streams_[camera] = std::move(s);
}

void Emulator::addPv(int width, int height, const PvCalibration& calibration) {
  auto s = std::make_unique<Stream>();
  s->port = Port::pv;
  s->width = width;
  s->height = height;
  s->calibration = encodePvCalibration(calibration);
  streams_[Port::pv] = std::move(s);
}

void Emulator::addVoice() { voice_ = true; }

void Emulator::addUnityScene(std::function<void(const UnityScene&)> on_batch) {
  unity_ = true;
  on_unity_batch_ = std::move(on_batch);
}

std::uint16_t Emulator::port(Port stream_port) const {
  if (stream_port == Port::remote_configuration) return rc_listener_ ? rc_listener_->port() : 0;
  if (stream_port == Port::voice_input) return voice_listener_ ? voice_listener_->port() : 0;
  if (stream_port == Port::unity_message_queue) return unity_listener_ ? unity_listener_->port() : 0;
  return stream(stream_port).listener ? stream(stream_port).listener->port() : 0;
}

Emulator::Stream& Emulator::stream(Port port) const {
  const auto it = streams_.find(port);
  if (it == streams_.end()) throw InvalidInput("hl2ss emulator: no stream on port " + std::to_string(static_cast<int>(port)));
  return *it->second;
}

void Emulator::start() {
  if (started_) return;
  const auto portOf = [&](Port p) -> std::uint16_t { return options_.port_base == 0 ? 0 : portNumber(p, options_.port_base); };
  for (auto& [port, s] : streams_) s->listener = std::make_unique<net::TcpListener>(options_.bind_address, portOf(port));
  rc_listener_ = std::make_unique<net::TcpListener>(options_.bind_address, portOf(Port::remote_configuration));
  if (voice_) voice_listener_ = std::make_unique<net::TcpListener>(options_.bind_address, portOf(Port::voice_input));
  if (unity_) unity_listener_ = std::make_unique<net::TcpListener>(options_.bind_address, portOf(Port::unity_message_queue));
  started_ = true;
  for (auto& [port, s] : streams_) threads_.emplace_back([this, st = s.get()](std::stop_token stop) { acceptLoop(*st, stop); });
  threads_.emplace_back([this](std::stop_token stop) { acceptSessions(*rc_listener_, &Emulator::serveRemoteConfiguration, stop); });
  if (voice_) threads_.emplace_back([this](std::stop_token stop) { acceptSessions(*voice_listener_, &Emulator::serveVoice, stop); });
  if (unity_) threads_.emplace_back([this](std::stop_token stop) { acceptSessions(*unity_listener_, &Emulator::serveUnity, stop); });
}

void Emulator::acceptSessions(net::TcpListener& listener, void (Emulator::*serve)(net::TcpStream, std::stop_token), std::stop_token stop) {
  std::vector<std::jthread> sessions;  // joined (each told to stop) when this loop ends
  while (!stop.stop_requested())
    if (auto c = listener.accept(kPollS))
      sessions.emplace_back([this, serve, conn = std::make_shared<net::TcpStream>(std::move(*c))](std::stop_token s) {
        (this->*serve)(std::move(*conn), s);
      });
}

void Emulator::stop() {
  if (!started_) return;
  for (auto& t : threads_) t.request_stop();
  threads_.clear();  // joins the accept loops (and the remote configuration sessions with them)
  std::lock_guard lock(mutex_);
  for (auto& [port, s] : streams_) {
    for (auto& c : s->clients) c->close();
    s->clients.clear();  // each sender thread joins when its client goes
  }
  started_ = false;
}

void Emulator::acceptLoop(Stream& s, std::stop_token stop) {
  while (!stop.stop_requested())
    if (auto connection = s.listener->accept(kPollS)) {
      try {
        serveConnection(s, std::move(*connection));
      } catch (const std::exception& e) {
        log::warning("hl2ss emulator: port " + std::to_string(static_cast<int>(s.port)) + ": " + e.what());
      }
    }
}

void Emulator::serveConnection(Stream& s, net::TcpStream connection) {
  // The request: one mode byte for a calibration, else its size is known once its fixed part (with the option
  // count) is in.
  const auto sizeOf = [&](std::span<const std::uint8_t> r) {
    return s.port == Port::ahat ? ahatRequestSize(r) : s.port == Port::pv ? pvRequestSize(r) : vlcRequestSize(r);
  };
  std::vector<std::uint8_t> request = connection.receiveExactly(1, kSendTimeoutS);
  if (s.port == Port::pv && servePvControl(s, connection, request[0])) return;
  if ((request[0] & 3) != static_cast<std::uint8_t>(StreamMode::calibration)) {
    for (std::size_t need = 0; (need = sizeOf(request)) == 0 || request.size() < need;) {
      const auto more = connection.receiveExactly(need == 0 ? 1 : need - request.size(), kSendTimeoutS);
      request.insert(request.end(), more.begin(), more.end());
    }
  }
  const StreamMode mode = static_cast<StreamMode>(request[0] & 3);
  if (mode == StreamMode::calibration) {
    std::vector<std::uint8_t> reply = s.calibration;
    if (s.fault.short_calibration) reply.resize(reply.size() - 4);
    connection.sendAll(reply, kSendTimeoutS);
    return;  // the client closes
  }
  auto client = std::make_shared<Client>();
  VideoEncoderOptions video;
  std::uint32_t bitrate = 0;
  if (s.port == Port::ahat) {
    const AhatRequest r = decodeAhatRequest(request);
    if (r.profile_z != DepthProfile::same)
      throw InvalidInput("the emulator serves AHAT's depth profile 'same' only (not Zdepth)");
    client->divisor = r.divisor;
    video = {r.profile_ab, kAhatWidth, kAhatHeight, 45};
    bitrate = r.bitrate;
  } else if (s.port == Port::pv) {
    const PvRequest r = decodePvRequest(request);
    if (r.width != s.width || r.height != s.height)
      throw InvalidInput("the emulator serves PV at " + std::to_string(s.width) + " x " + std::to_string(s.height) + " only (asked for " +
                         std::to_string(r.width) + " x " + std::to_string(r.height) + ")");
    client->divisor = r.divisor;
    video = {r.profile, r.width, r.height, r.framerate};
    bitrate = r.bitrate;
  } else {
    const VlcRequest r = decodeVlcRequest(request);
    client->divisor = r.divisor;
    video = {r.profile, kVlcWidth, kVlcHeight, 30};
    bitrate = r.bitrate;
  }
  if (isH26x(video.profile)) {
    // A bitrate of a few bits/s is a raw request's placeholder; a coded stream at it would be mush: the default.
    video.bitrate = bitrate >= 100'000 ? bitrate : 0;
    client->encoder = std::make_unique<VideoEncoder>(video);
  }
  client->with_pose = mode == StreamMode::data_with_pose;
  client->connection = std::move(connection);
  client->sender = std::jthread([c = client.get()] {
    for (;;) {
      Client::Item item;
      {
        std::unique_lock lock(c->mutex);
        c->ready.wait(lock, [&] { return c->closed || !c->queue.empty(); });
        if (c->closed) return;
        item = c->queue.front();
        c->queue.pop_front();
      }
      try {
        c->connection.sendAll(*item.bytes, kSendTimeoutS);
        if (item.close_after) c->close();
      } catch (const std::exception&) {
        c->close();
      }
    }
  });
  {
    std::lock_guard lock(mutex_);
    s.clients.push_back(std::move(client));
    ++s.accepted;
  }
  changed_.notify_all();
}

bool Emulator::servePvControl(Stream& s, net::TcpStream& connection, std::uint8_t first) {
  if ((first & 3) == 3) {  // the subsystem: start (with its capture options) or stop; the client closes
    if (first & 0x04) (void)connection.receiveExactly(kPvSubsystemOptionsBytes, kSendTimeoutS);
    std::lock_guard lock(mutex_);
    s.pv_subsystem = (first & 0x04) != 0;
    return true;
  }
  bool running = false;
  {
    std::lock_guard lock(mutex_);
    running = s.pv_subsystem;
  }
  if (!running) return true;  // the server closes a stream or a calibration asked for before the subsystem runs
  if ((first & 3) == static_cast<std::uint8_t>(StreamMode::calibration)) {
    // The video format it is asked in (width, height, frame rate), then the calibration of the camera.
    (void)connection.receiveExactly(5, kSendTimeoutS);
    std::vector<std::uint8_t> reply = s.calibration;
    if (s.fault.short_calibration) reply.resize(reply.size() - 4);
    connection.sendAll(reply, kSendTimeoutS);
    return true;
  }
  return false;
}

void Emulator::serveRemoteConfiguration(net::TcpStream connection, std::stop_token stop) {
  std::uint8_t command = 0;
  while (!stop.stop_requested()) {
    try {
      if (connection.receiveSome(std::span(&command, 1), kPollS) == 0) continue;
      ByteWriter reply;
      if (command == kGetApplicationVersion) {
        for (std::uint16_t v : options_.version) reply.u16(v);
      } else if (command == kGetUtcOffset) {
        reply.u64(utcOffsetTicks());
      } else if (command == kGetCurrentTime) {
        const std::uint32_t source = ByteReader(connection.receiveExactly(4, kSendTimeoutS), "time source").u32("source");
        const std::uint64_t utc = filetimeNow();
        reply.u64(source == 0 ? utc - utcOffsetTicks() : utc);
      } else {
        log::warning("hl2ss emulator: remote configuration command " + std::to_string(command) + " is not emulated; closing");
        return;
      }
      connection.sendAll(reply.data(), kSendTimeoutS);
    } catch (const std::exception&) {
      return;  // the client went
    }
  }
}

// Registration, then polls until 0x00 or the client goes (srv/ipc_vi.cpp Dispatch).
void Emulator::serveVoice(net::TcpStream connection, std::stop_token stop) {
  auto client = std::make_shared<VoiceClient>();
  try {
    std::vector<std::uint8_t> request;
    for (std::size_t need = 0; (need = voiceRegistrationSize(request)) == 0 || request.size() < need;) {
      const auto more = connection.receiveExactly(need == 0 ? 1 : need - request.size(), kSendTimeoutS);
      request.insert(request.end(), more.begin(), more.end());
    }
    client->phrases = decodeVoiceRegistration(request);
    if (client->phrases.empty()) return;  // the server refuses an empty list
    {
      std::lock_guard lock(mutex_);
      voice_clients_.push_back(client);
    }
    changed_.notify_all();
    std::uint8_t command = 0;
    while (!stop.stop_requested()) {
      if (connection.receiveSome(std::span(&command, 1), kPollS) == 0) continue;
      if (command == kVoiceStop) break;
      std::vector<VoiceResult> results;
      {
        std::lock_guard lock(mutex_);
        results.swap(client->pending);
      }
      connection.sendAll(encodeVoiceResults(results), kSendTimeoutS);
    }
  } catch (const std::exception& e) {
    log::info(std::string("hl2ss emulator: voice client gone: ") + e.what());
  }
  std::lock_guard lock(mutex_);
  std::erase(voice_clients_, client);
}

// Commands in, one u32 answer each out, as hl2ss/hl2ss/ipc_mq.cpp and the plugin do. The plugin applies a display
// list within one frame; a batch is what the client sent, seen once no display list is open.
void Emulator::serveUnity(net::TcpStream connection, std::stop_token stop) {
  std::vector<std::uint8_t> pending;
  std::array<std::uint8_t, 65536> chunk{};
  const auto dropped = [this, drops = unity_drops_.load()] { return unity_drops_.load() != drops; };
  try {
    while (!stop.stop_requested() && !dropped()) {
      const std::size_t got = connection.receiveSome(chunk, kPollS);
      if (got == 0) {
        if (connection.peerClosed()) break;
        continue;
      }
      pending.insert(pending.end(), chunk.begin(), chunk.begin() + static_cast<std::ptrdiff_t>(got));
      ByteWriter answers;
      std::size_t used = 0;
      {
        std::lock_guard lock(mutex_);
        for (std::size_t size = 0; (size = unityCommandSize(std::span(pending).subspan(used))) != 0 && pending.size() - used >= size; used += size)
          answers.u32(unity_scene_.apply(decodeUnityCommand(std::span(pending).subspan(used, size))));
        if (used > 0 && !unity_scene_.inDisplayList()) {
          ++unity_batches_;
          if (on_unity_batch_) on_unity_batch_(unity_scene_);
        }
      }
      pending.erase(pending.begin(), pending.begin() + static_cast<std::ptrdiff_t>(used));
      if (!answers.data().empty()) {
        changed_.notify_all();
        connection.sendAll(answers.data(), kSendTimeoutS);
      }
    }
  } catch (const std::exception& e) {  // the client went, or sent a command over 16 MiB
    log::info(std::string("hl2ss emulator: Unity scene client gone: ") + e.what());
  }
  std::lock_guard lock(mutex_);
  (void)unity_scene_.apply({static_cast<std::uint32_t>(UnityCommandId::disconnect), {}});  // as the server tells the plugin
}

UnityScene Emulator::unityScene() const {
  std::lock_guard lock(mutex_);
  return unity_scene_;
}

bool Emulator::waitForUnityBatches(std::size_t n, double timeout_s) const {
  std::unique_lock lock(mutex_);
  return changed_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return unity_batches_ >= n; });
}

void Emulator::say(const std::string& phrase, std::uint64_t start_ticks) {
  std::lock_guard lock(mutex_);
  for (auto& c : voice_clients_) {
    const auto it = std::find(c->phrases.begin(), c->phrases.end(), phrase);
    if (it == c->phrases.end()) continue;
    // High confidence, half a second long (a short command word).
    c->pending.push_back({static_cast<std::uint32_t>(it - c->phrases.begin()), 0, 5'000'000, start_ticks, 0.9});
  }
}

std::size_t Emulator::voiceClients() const {
  std::lock_guard lock(mutex_);
  return voice_clients_.size();
}

bool Emulator::waitForVoiceClients(std::size_t n, double timeout_s) const {
  std::unique_lock lock(mutex_);
  return changed_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return voice_clients_.size() >= n; });
}

void Emulator::sendAhat(const AhatFrame& frame, std::uint64_t timestamp_ticks, const std::optional<geometry::Rigid3>& world_from_rig) {
  send(Port::ahat, [&](VideoEncoder* e) {
    return e ? encodeAhatCodedPayload(e->encode(ahatPictureOf(frame)), frame.sensor_ticks) : encodeAhatRawPayload(frame);
  }, timestamp_ticks, world_from_rig);
}

void Emulator::sendVlc(Port camera, const VlcFrame& frame, std::uint64_t timestamp_ticks, const std::optional<geometry::Rigid3>& world_from_rig) {
  send(camera, [&](VideoEncoder* e) { return e ? encodeVlcCodedPayload(frame, *e) : encodeVlcRawPayload(frame); }, timestamp_ticks, world_from_rig);
}

void Emulator::sendPv(const sensors::ImageU8& rgb, const PvMetadata& metadata, std::uint64_t timestamp_ticks,
                      const std::optional<geometry::Rigid3>& world_from_pv) {
  send(Port::pv, [&](VideoEncoder* e) { return e ? encodePvCodedPayload(rgb, metadata, *e) : encodePvRawPayload(rgb, metadata); },
       timestamp_ticks, world_from_pv ? std::optional(*world_from_pv * windowsCameraFromCamera()) : std::nullopt);
}

void Emulator::send(Port port, const PayloadOf& payload_of, std::uint64_t timestamp_ticks, const std::optional<geometry::Rigid3>& pose) {
  Stream& s = stream(port);
  std::lock_guard lock(mutex_);
  if (s.fault.stall) return;
  StreamPacket packet;
  packet.timestamp_ticks = timestamp_ticks;
  std::array<float, 16> sent{};  // all zeros: not located
  if (s.fault.nan_pose) sent.fill(std::numeric_limits<float>::quiet_NaN());
  else if (pose && !s.fault.invalid_pose) sent = encodePose(*pose);
  const bool broken = s.fault.truncate || s.fault.corrupt;
  const auto packetOf = [&](std::vector<std::uint8_t> payload, bool with_pose) {
    packet.payload = std::move(payload);
    packet.pose = with_pose ? std::optional(sent) : std::nullopt;
    std::vector<std::uint8_t> encoded = encodePacket(packet);
    if (s.fault.corrupt)  // the payload size field (bytes 8-11) says 1 GiB
      for (int k = 0; k < 4; ++k) encoded[8 + static_cast<std::size_t>(k)] = static_cast<std::uint8_t>((1u << 30) >> (8 * k));
    if (s.fault.truncate) encoded.resize(encoded.size() / 2);
    return std::make_shared<const std::vector<std::uint8_t>>(std::move(encoded));
  };
  std::optional<std::vector<std::uint8_t>> raw;  // made once for every raw client
  std::shared_ptr<const std::vector<std::uint8_t>> raw_with_pose, raw_without_pose;
  dropClosed(s);
  for (auto& c : s.clients) {
    if (c->offered++ % c->divisor != 0) continue;
    std::shared_ptr<const std::vector<std::uint8_t>> bytes;
    if (c->encoder) {
      {
        // A slow coded client loses frames before its encoder, never after: a unit dropped from its queue would
        // leave the next ones referring to a picture the decoder never had.
        std::lock_guard client_lock(c->mutex);
        if (c->queue.size() >= kClientQueue) continue;
      }
      bytes = packetOf(payload_of(c->encoder.get()), c->with_pose);
    } else {
      auto& shared = c->with_pose ? raw_with_pose : raw_without_pose;
      if (!raw) raw = payload_of(nullptr);
      if (!shared) shared = packetOf(*raw, c->with_pose);
      bytes = shared;
    }
    {
      std::lock_guard client_lock(c->mutex);
      c->queue.push_back({bytes, broken});
      if (c->queue.size() > kClientQueue) c->queue.pop_front();
    }
    ++s.queued;
    c->ready.notify_one();
  }
  if (broken) s.fault.truncate = s.fault.corrupt = false;  // once; the client reconnects to a sound stream
}

void Emulator::disconnectClients(Port port) {
  if (port == Port::unity_message_queue) {  // each Unity session ends at its next poll
    std::lock_guard lock(mutex_);
    ++unity_drops_;
    return;
  }
  Stream& s = stream(port);
  std::lock_guard lock(mutex_);
  for (auto& c : s.clients) c->close();
  s.clients.clear();
}

void Emulator::setFault(Port port, const StreamFault& fault) {
  Stream& s = stream(port);
  std::lock_guard lock(mutex_);
  s.fault = fault;
}

std::size_t Emulator::clients(Port port) const {
  Stream& s = stream(port);
  std::lock_guard lock(mutex_);
  dropClosed(s);
  return s.clients.size();
}

void Emulator::setUtcOffsetTicks(std::uint64_t ticks) {
  std::lock_guard lock(mutex_);
  options_.utc_offset_ticks = ticks;
}

std::uint64_t Emulator::utcOffsetTicks() const {
  std::lock_guard lock(mutex_);
  if (options_.utc_offset_ticks != 0) return options_.utc_offset_ticks;
  return filetimeNow();  // not set: the device's clock reads 0 now
}

bool Emulator::waitForFirstClient(double timeout_s) const {
  std::unique_lock lock(mutex_);
  return changed_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] {
    if (!voice_clients_.empty()) return true;
    for (const auto& [port, s] : streams_)
      if (s->accepted > 0) return true;
    return false;
  });
}

std::uint64_t Emulator::framesQueued(Port port) const {
  const Stream& s = stream(port);
  std::lock_guard lock(mutex_);
  return s.queued;
}

bool Emulator::waitForAccepted(Port port, std::size_t n, double timeout_s) const {
  std::unique_lock lock(mutex_);
  const Stream& s = stream(port);
  return changed_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return s.accepted >= n; });
}

void Emulator::dropClosed(Stream& s) {
  std::erase_if(s.clients, [](const auto& c) {
    if (c->connection.peerClosed()) c->close();
    std::lock_guard l(c->mutex);
    return c->closed;
  });
}

}  // namespace hipnav::devices::hl2ss
