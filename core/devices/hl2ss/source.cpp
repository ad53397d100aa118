// Hl2ssSource: one loop on the base's thread; each stream's socket waited on with a short timeout, so a stall is
// seen within stall_s and the stop token within 50 ms.
#include "devices/hl2ss/source.h"

#include <algorithm>
#include <cstdlib>
#include <chrono>
#include <condition_variable>
#include <deque>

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
}

Hl2ssSource::~Hl2ssSource() { stopAndJoin(); }

std::vector<sensors::StreamInfo> Hl2ssSource::streams() const {
  return {{"tof", sensors::StreamKind::tof, 45.0}, {"headset", sensors::StreamKind::pose, 45.0}};
}

std::int64_t Hl2ssSource::now() const { return options_.clock_ns(); }

std::vector<Hl2ssStreamStatus> Hl2ssSource::statuses() const {
  std::lock_guard lock(mutex_);
  Hl2ssStreamStatus s = ahat_->status;
  // Judged now, not when the loop last looked: a stalled stream is lost the moment stall_s has passed.
  if (s.status == "ok" && s.last_packet_ns && now() - *s.last_packet_ns > static_cast<std::int64_t>(options_.stall_s * 1e9)) {
    s.status = "lost";
    s.reason = "no frame for " + std::to_string((now() - *s.last_packet_ns) / 1'000'000) + " ms";
  }
  return {s};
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
  std::lock_guard lock(mutex_);
  c.status.status = status;
  c.status.reason = reason;
}

void Hl2ssSource::configure() {
  Hl2ssDeviceInfo info = fetchHl2ssDeviceInfo(options_);
  auto map = std::make_shared<const sensors::UnprojectionMap>(ahatUnprojection(info.ahat));
  std::lock_guard lock(mutex_);
  utc_offset_ticks_ = info.utc_offset_ticks;
  ahat_map_ = std::move(map);
  holo_from_tof_ = info.holo_from_tof;
  steady_minus_unix_ns_ = steadyNs() - unixNs();
}

void Hl2ssSource::open(Channel& c) {
  c.connection = net::TcpStream::connect(options_.host, portOf(options_, c.port), options_.connect_timeout_s);
  c.connection.sendAll(c.request, options_.connect_timeout_s);
  c.assembler = std::make_unique<PacketAssembler>(true, "hl2ss " + c.name);
  std::lock_guard lock(mutex_);
  ++c.status.connections;
  c.status.status = "connecting";
  c.status.reason = "connected, waiting for a frame";
  c.status.last_packet_ns = now();  // the stall clock starts at the connection
}

void Hl2ssSource::waitBackoff(Channel& c, std::stop_token stop) {
  std::mutex m;
  std::condition_variable_any cv;
  std::unique_lock lock(m);
  cv.wait_for(lock, stop, std::chrono::duration<double>(c.backoff_s), [] { return false; });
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
    std::lock_guard lock(mutex_);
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
          std::lock_guard lock(mutex_);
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

void Hl2ssSource::run(std::stop_token stop) {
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
