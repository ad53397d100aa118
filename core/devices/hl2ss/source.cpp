// Hl2ssSource: one loop on the base's thread; each stream's socket waited on with a short timeout, so a stall is
// seen within stall_s and the stop token within 50 ms.
#include "devices/hl2ss/source.h"

#include <algorithm>
#include <cstdlib>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <iomanip>
#include <sstream>

#include <nlohmann/json.hpp>

#include "base/tcp.h"
#include "devices/hl2ss/bytes.h"

namespace hipnav::devices::hl2ss {
namespace {

constexpr double kPollS = 0.02;
constexpr double kCalibrationTimeoutS = 5.0;
constexpr std::uint8_t kGetUtcOffset = 0x01;  // remote configuration (viewer/hl2ss.py ipc_rc)
constexpr std::size_t kOffsetWindow = 64;

std::int64_t steadyNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
std::int64_t unixNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
}

// Waits `seconds` or until stopped, whichever comes first.
void pause(std::stop_token stop, double seconds) {
  std::mutex m;
  std::condition_variable_any cv;
  std::unique_lock lock(m);
  cv.wait_for(lock, stop, std::chrono::duration<double>(seconds), [] { return false; });
}

std::uint16_t portOf(const Hl2ssSourceOptions& o, Port port) {
  const auto it = o.ports.find(port);
  return it != o.ports.end() ? it->second : portNumber(port, o.port_base);
}

}  // namespace

bool isHl2ssSpec(const std::string& spec) { return spec.rfind("hl2ss:", 0) == 0; }

Hl2ssSourceOptions parseHl2ssSpec(const std::string& spec) {
  const std::string prefix = "hl2ss:";
  if (!isHl2ssSpec(spec) || spec.size() == prefix.size()) throw InvalidInput("'" + spec + "' is not hl2ss:HOST[:PORT_BASE]");
  Hl2ssSourceOptions o;
  const std::string rest = spec.substr(prefix.size());
  const auto colon = rest.find(':');
  o.host = rest.substr(0, colon);
  if (colon != std::string::npos) {
    const std::string base = rest.substr(colon + 1);
    char* end = nullptr;
    const long value = std::strtol(base.c_str(), &end, 10);
    if (base.empty() || *end != '\0' || value < 1 || value > 65535 - 21)
      throw InvalidInput(spec + ": the port base '" + base + "' is not a number from 1 to 65514");
    o.port_base = static_cast<std::uint16_t>(value);
  }
  return o;
}

Hl2ssDeviceInfo fetchHl2ssDeviceInfo(const Hl2ssSourceOptions& options) {
  Hl2ssDeviceInfo info;
  net::TcpStream rc = net::TcpStream::connect(options.host, portOf(options, Port::remote_configuration), options.connect_timeout_s);
  rc.sendAll(std::vector<std::uint8_t>{kGetUtcOffset}, kCalibrationTimeoutS);
  info.utc_offset_ticks = ByteReader(rc.receiveExactly(8, kCalibrationTimeoutS), "remote configuration UTC offset").u64("offset");
  net::TcpStream calibration = net::TcpStream::connect(options.host, portOf(options, Port::ahat), options.connect_timeout_s);
  calibration.sendAll(calibrationRequest(), kCalibrationTimeoutS);
  info.ahat = decodeAhatCalibration(calibration.receiveExactly(kAhatCalibrationFloats * 4, kCalibrationTimeoutS));
  info.holo_from_tof = cameraFromRig(info.ahat).inverse();
  return info;
}

// Holds the status lock for a change and wakes waitForStatuses once it is made.
struct Hl2ssSource::StatusChange {
  explicit StatusChange(const Hl2ssSource& s) : source(s), lock(s.mutex_) {}
  ~StatusChange() {
    lock.unlock();
    source.changed_.notify_all();
  }
  const Hl2ssSource& source;
  std::unique_lock<std::mutex> lock;
};

struct Hl2ssSource::Channel {
  std::string name;
  Port port;
  net::TcpStream connection;
  std::unique_ptr<PacketAssembler> assembler;
  std::vector<std::uint8_t> request;
  Hl2ssStreamStatus status;
  double backoff_s = 0;
  std::uint64_t sequence = 0;
  std::deque<double> offsets_ms;
};

Hl2ssSource::Hl2ssSource(Hl2ssSourceOptions options) : options_(std::move(options)) {
  if (!options_.clock_ns) options_.clock_ns = steadyNs;
  if (!(options_.stall_s > 0)) throw InvalidInput("hl2ss: stall_s must be positive");
  ahat_ = std::make_unique<Channel>();
  ahat_->name = "ahat";
  ahat_->port = Port::ahat;
  ahat_->request = encodeRequest(AhatRequest{});  // data with pose, every frame, raw
  ahat_->status = {"ahat", "connecting", "", 0, 0, 0, 0, std::nullopt, std::nullopt};
  ahat_->backoff_s = options_.first_backoff_s;
  voice_ = std::make_unique<Channel>();
  voice_->name = "voice";
  voice_->port = Port::voice_input;
  voice_->status = {"voice", options_.voice ? "connecting" : "off", "", 0, 0, 0, 0, std::nullopt, std::nullopt};
  voice_->backoff_s = options_.first_backoff_s;
}

Hl2ssSource::~Hl2ssSource() { stopAndJoin(); }

std::vector<sensors::StreamInfo> Hl2ssSource::streams() const {
  std::vector<sensors::StreamInfo> streams = {{"tof", sensors::StreamKind::tof, 45.0}, {"headset", sensors::StreamKind::pose, 45.0}};
  if (options_.voice) streams.push_back({"voice", sensors::StreamKind::event, 0.0});
  return streams;
}

std::int64_t Hl2ssSource::now() const { return options_.clock_ns(); }

std::vector<Hl2ssStreamStatus> Hl2ssSource::statuses() const {
  std::lock_guard lock(mutex_);
  return statusesLocked();
}

bool Hl2ssSource::waitForStatuses(const std::function<bool(const std::vector<Hl2ssStreamStatus>&)>& done, double timeout_s) const {
  std::unique_lock lock(mutex_);
  return changed_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return done(statusesLocked()); });
}

std::vector<Hl2ssStreamStatus> Hl2ssSource::statusesLocked() const {
  Hl2ssStreamStatus s = ahat_->status;
  // Judged now, not when the loop last looked: a stalled stream is lost the moment stall_s has passed.
  if (s.status == "ok" && s.last_packet_ns && now() - *s.last_packet_ns > static_cast<std::int64_t>(options_.stall_s * 1e9)) {
    s.status = "lost";
    s.reason = "no frame for " + std::to_string((now() - *s.last_packet_ns) / 1'000'000) + " ms";
  }
  if (!options_.voice) return {s};
  return {s, voice_->status};
}

std::vector<sensors::DeviceStatus> Hl2ssSource::deviceStatuses() const {
  std::vector<sensors::DeviceStatus> out;
  for (const Hl2ssStreamStatus& s : statuses()) {
    std::string reason = s.reason;
    if (s.status == "ok" && s.clock_offset_ms) {
      std::ostringstream os;
      os << std::fixed << std::setprecision(1) << "clock offset " << *s.clock_offset_ms << " ms";
      reason = os.str();
    }
    out.push_back({"hl2ss " + s.name, s.status, reason});
  }
  return out;
}

std::optional<geometry::Rigid3> Hl2ssSource::holoFromTof() const {
  std::lock_guard lock(mutex_);
  return holo_from_tof_;
}

std::optional<std::uint64_t> Hl2ssSource::utcOffsetTicks() const {
  std::lock_guard lock(mutex_);
  return utc_offset_ticks_;
}

void Hl2ssSource::setStatus(Channel& c, const std::string& status, const std::string& reason) {
  const StatusChange change(*this);
  c.status.status = status;
  c.status.reason = reason;
}

void Hl2ssSource::configure() {
  Hl2ssDeviceInfo info = fetchHl2ssDeviceInfo(options_);
  auto map = std::make_shared<const sensors::UnprojectionMap>(ahatUnprojection(info.ahat));
  const StatusChange change(*this);
  utc_offset_ticks_ = info.utc_offset_ticks;
  ahat_map_ = std::move(map);
  holo_from_tof_ = info.holo_from_tof;
  steady_minus_unix_ns_ = steadyNs() - unixNs();
}

void Hl2ssSource::open(Channel& c) {
  c.connection = net::TcpStream::connect(options_.host, portOf(options_, c.port), options_.connect_timeout_s);
  c.connection.sendAll(c.request, options_.connect_timeout_s);
  c.assembler = std::make_unique<PacketAssembler>(true, "hl2ss " + c.name);
  const StatusChange change(*this);
  ++c.status.connections;
  c.status.status = "connecting";
  c.status.reason = "connected, waiting for a frame";
  c.status.last_packet_ns = now();  // the stall clock starts at the connection
}

void Hl2ssSource::waitBackoff(Channel& c, std::stop_token stop) {
  pause(stop, c.backoff_s);
  c.backoff_s = std::min(c.backoff_s * 2, options_.max_backoff_s);
}

void Hl2ssSource::handleAhat(Channel& c, const StreamPacket& packet) {
  std::shared_ptr<const sensors::UnprojectionMap> map;
  std::uint64_t offset = 0;
  std::int64_t steady_minus_unix = 0;
  {
    std::lock_guard lock(mutex_);
    map = ahat_map_;
    offset = *utc_offset_ticks_;
    steady_minus_unix = steady_minus_unix_ns_;
  }
  AhatFrame frame = decodeAhatRawPayload(packet.payload);  // throws InvalidInput: a bad packet
  std::optional<geometry::Rigid3> world_from_rig;
  std::string pose_status = "ok";
  try {
    if (packet.pose) world_from_rig = worldFromRig(*packet.pose);
    if (!world_from_rig) pose_status = "not_located";
  } catch (const InvalidInput&) {
    pose_status = "bad_frame";
  }
  const sensors::FrameHeader header{c.sequence++, static_cast<std::int64_t>(packet.timestamp_ticks) * 100,
                                    unixNanosecondsOfTicks(packet.timestamp_ticks, offset) + steady_minus_unix};
  {
    // The status first: whoever has the frame sees the stream's state as of it.
    const StatusChange change(*this);
    ++c.status.frames;
    c.status.status = "ok";
    c.status.reason.clear();
    if (pose_status != "ok") ++c.status.not_located;
    c.status.last_packet_ns = now();
    c.offsets_ms.push_back(static_cast<double>(*c.status.last_packet_ns - header.host_time_ns) * 1e-6);
    if (c.offsets_ms.size() > kOffsetWindow) c.offsets_ms.pop_front();
    c.status.clock_offset_ms = *std::min_element(c.offsets_ms.begin(), c.offsets_ms.end());
    c.backoff_s = options_.first_backoff_s;  // a working stream resets the backoff
  }
  // The pose first: the trackers anchor the frame with the head pose at its instant, which is this one.
  publish("headset", std::make_shared<sensors::Frame>(
                         sensors::PoseRecord{header, "anchor", "holo", world_from_rig.value_or(geometry::Rigid3()), pose_status, 0}));
  publish("tof", std::make_shared<sensors::Frame>(tofFrameOf(std::move(frame), map, header)));
}

void Hl2ssSource::receive(Channel& c, std::stop_token stop) {
  std::vector<std::uint8_t> buffer(1 << 20);
  while (!stop.stop_requested()) {
    const std::size_t n = c.connection.receiveSome(buffer, kPollS);  // throws NetworkError when closed
    if (n > 0) {
      c.assembler->append(std::span(buffer).first(n));  // throws InvalidInput: out of step
      while (auto packet = c.assembler->next()) {
        try {
          handleAhat(c, *packet);
        } catch (const InvalidInput& e) {
          const StatusChange change(*this);
          ++c.status.bad_packets;
          c.status.reason = e.what();
        }
      }
    }
    std::int64_t last = 0;
    {
      std::lock_guard lock(mutex_);
      last = c.status.last_packet_ns.value_or(now());
    }
    if (now() - last > static_cast<std::int64_t>(options_.stall_s * 1e9))
      throw net::NetworkError("no frame for " + std::to_string((now() - last) / 1'000'000) + " ms");
  }
}

// The voice channel, on its own thread: register the phrases, then poll until stopped; reconnect as the AHAT does.
void Hl2ssSource::runVoice(std::stop_token stop) {
  while (!stop.stop_requested()) {
    try {
      net::TcpStream connection = net::TcpStream::connect(options_.host, portOf(options_, Port::voice_input), options_.connect_timeout_s);
      connection.sendAll(encodeVoiceRegistration(workflowPhrases()), options_.connect_timeout_s);
      {
        const StatusChange change(*this);
        ++voice_->status.connections;
        voice_->status.status = "ok";
        voice_->status.reason = "listening for " + std::to_string(workflowPhrases().size()) + " phrases";
      }
      pollVoice(connection, stop);  // until stopped
      connection.sendAll(std::vector<std::uint8_t>{kVoiceStop}, options_.connect_timeout_s);
      return;
    } catch (const InvalidInput& e) {
      setStatus(*voice_, "bad_packet", e.what());
    } catch (const net::NetworkError& e) {
      setStatus(*voice_, "lost", e.what());
    }
    waitBackoff(*voice_, stop);
  }
}

void Hl2ssSource::pollVoice(net::TcpStream& connection, std::stop_token stop) {
  while (!stop.stop_requested()) {
    pause(stop, options_.voice_poll_s);
    if (stop.stop_requested()) return;
    connection.sendAll(std::vector<std::uint8_t>{kVoicePoll}, kCalibrationTimeoutS);
    const std::uint32_t count = ByteReader(connection.receiveExactly(4, kCalibrationTimeoutS), "hl2ss voice poll").u32("count");
    if (count > kMaxVoiceResults) throw InvalidInput("hl2ss voice poll: " + std::to_string(count) + " results at once (at most 4096)");
    const std::vector<std::uint8_t> bytes = connection.receiveExactly(count * kVoiceResultBytes, kCalibrationTimeoutS);
    for (std::uint32_t i = 0; i < count; ++i)
      publishVoice(decodeVoiceResult(std::span(bytes).subspan(i * kVoiceResultBytes, kVoiceResultBytes)));
    voice_->backoff_s = options_.first_backoff_s;
  }
}

void Hl2ssSource::publishVoice(const VoiceResult& result) {
  const std::vector<std::string>& phrases = workflowPhrases();
  std::uint64_t offset = 0;
  std::int64_t steady_minus_unix = 0;
  {
    const StatusChange change(*this);
    if (result.index >= phrases.size()) {
      ++voice_->status.bad_packets;
      voice_->status.reason = "a result for phrase " + std::to_string(result.index) + " of " + std::to_string(phrases.size());
      return;
    }
    if (result.confidence > options_.max_voice_confidence) return;  // not sure enough to act on
    ++voice_->status.frames;
    voice_->status.last_packet_ns = now();
    offset = utc_offset_ticks_.value_or(0);
    steady_minus_unix = steady_minus_unix_ns_;
  }
  // Its start is UTC (FILETIME): on the device's clock, that less the offset; on the host's, Unix time moved.
  const std::int64_t qpc_ticks = result.start_ticks >= offset ? static_cast<std::int64_t>(result.start_ticks - offset) : 0;
  const sensors::FrameHeader header{voice_->sequence++, qpc_ticks * 100, unixNanosecondsOfTicks(static_cast<std::uint64_t>(qpc_ticks), offset) + steady_minus_unix};
  const nlohmann::json event = {{"command", phrases[result.index]}, {"source", "voice"}, {"confidence", result.confidence}};
  publish("voice", std::make_shared<sensors::Frame>(sensors::EventRecord{header, "command", event.dump()}));
}

void Hl2ssSource::run(std::stop_token stop) {
  std::jthread voice;
  if (options_.voice) voice = std::jthread([this](std::stop_token s) { runVoice(s); });
  const std::stop_callback stop_voice(stop, [&voice] { voice.request_stop(); });
  bool configured = false;
  while (!stop.stop_requested()) {
    try {
      if (!configured) {
        configure();
        configured = true;
      }
      open(*ahat_);
      receive(*ahat_, stop);
    } catch (const InvalidInput& e) {  // a calibration or a stream out of step
      setStatus(*ahat_, configured ? "bad_packet" : "bad_calibration", e.what());
    } catch (const net::NetworkError& e) {
      setStatus(*ahat_, "lost", e.what());
    }
    ahat_->connection.close();
    if (!stop.stop_requested()) waitBackoff(*ahat_, stop);
  }
}

}  // namespace hipnav::devices::hl2ss
