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
#include "geometry/pose_json.h"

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

// The hl2ss client's default bitrate (viewer/hl2ss_lnm.py:11-31): w h fps 12 / 75 for H.264, / 150 for H.265, times
// `factor` (16 for the AHAT's depth and brightness in one picture); 1 for raw (the server refuses 0).
std::uint32_t requestBitrate(VideoProfile profile, int width, int height, int fps, int factor) {
  if (!isH26x(profile)) return 1;
  const double per = profile == VideoProfile::h265_main ? 1.0 / 150 : 1.0 / 75;
  return static_cast<std::uint32_t>(static_cast<double>(width) * height * fps * 12 * per * factor);
}

std::uint16_t portOf(const Hl2ssSourceOptions& o, Port port) {
  const auto it = o.ports.find(port);
  return it != o.ports.end() ? it->second : portNumber(port, o.port_base);
}

}  // namespace

bool isHl2ssSpec(const std::string& spec) { return spec.rfind("hl2ss:", 0) == 0; }

Hl2ssSourceOptions parseHl2ssSpec(const std::string& spec) {
  const std::string prefix = "hl2ss:";
  if (!isHl2ssSpec(spec) || spec.size() == prefix.size() || spec[prefix.size()] == ':' || spec[prefix.size()] == '/')
    throw InvalidInput("'" + spec + "' is not " + kHl2ssSpecForm);
  Hl2ssSourceOptions o;
  std::string rest = spec.substr(prefix.size());
  if (const auto slash = rest.find('/'); slash != std::string::npos) {
    o.ahat = o.vlc = false;
    std::stringstream list(rest.substr(slash + 1));
    for (std::string item; std::getline(list, item, ',');) {
      const auto colon = item.find(':');
      const std::string sensor = item.substr(0, colon);
      VideoProfile profile = VideoProfile::raw;
      try {
        if (colon != std::string::npos) profile = videoProfileNamed(item.substr(colon + 1));
      } catch (const InvalidInput& e) {
        throw InvalidInput(spec + ": " + sensor + ": " + e.what());
      }
      if (sensor == "ahat") o.ahat = true, o.ahat_profile = profile;
      else if (sensor == "vlc") o.vlc = true, o.vlc_profile = profile;
      else if (sensor == "pv") o.pv = true, o.pv_profile = profile;
      else throw InvalidInput(spec + ": the sensor '" + sensor + "' is not ahat, vlc or pv");
    }
    if (!o.ahat && !o.vlc) throw InvalidInput(spec + ": no ahat or vlc after '/' (the PV camera is placed on the rig by their poses)");
    rest.resize(slash);
  }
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

namespace {
const std::pair<const char*, VideoProfile> kProfileNames[] = {{"raw", VideoProfile::raw},
                                                              {"h264", VideoProfile::h264_main},
                                                              {"h264-base", VideoProfile::h264_base},
                                                              {"h264-high", VideoProfile::h264_high},
                                                              {"h265", VideoProfile::h265_main}};
}  // namespace

VideoProfile videoProfileNamed(const std::string& name) {
  for (const auto& [spelling, profile] : kProfileNames)
    if (name == spelling) return profile;
  throw InvalidInput("the profile '" + name + "' is not raw, h264, h264-base, h264-high or h265");
}

std::string rigCalibrationJson(const Hl2ssRig& rig) {
  nlohmann::json j = nlohmann::json::object();
  if (rig.holo_from_tof) j["holo_from_tof"] = geometry::rowMajorJson(*rig.holo_from_tof);
  if (rig.holo_from_stereo_left) j["holo_from_stereo_left"] = geometry::rowMajorJson(*rig.holo_from_stereo_left);
  if (rig.holo_from_pv) j["holo_from_pv"] = geometry::rowMajorJson(*rig.holo_from_pv);
  return j.dump();
}

namespace {

std::uint64_t fetchUtcOffset(const Hl2ssSourceOptions& options) {
  net::TcpStream rc = net::TcpStream::connect(options.host, portOf(options, Port::remote_configuration), options.connect_timeout_s);
  rc.sendAll(std::vector<std::uint8_t>{kGetUtcOffset}, kCalibrationTimeoutS);
  return ByteReader(rc.receiveExactly(8, kCalibrationTimeoutS), "remote configuration UTC offset").u64("offset");
}

// The server processes one connection of a stream at a time: the subsystem's start is its own connection.
void startPvSubsystem(const Hl2ssSourceOptions& options) {
  net::TcpStream control = net::TcpStream::connect(options.host, portOf(options, Port::pv), options.connect_timeout_s);
  control.sendAll(startPvSubsystemRequest(), options.connect_timeout_s);
}

std::vector<std::uint8_t> fetchCalibration(const Hl2ssSourceOptions& options, Port port, std::size_t floats,
                                           const std::vector<std::uint8_t>& request = calibrationRequest()) {
  try {
    net::TcpStream calibration = net::TcpStream::connect(options.host, portOf(options, port), options.connect_timeout_s);
    calibration.sendAll(request, kCalibrationTimeoutS);
    return calibration.receiveExactly(floats * 4, kCalibrationTimeoutS);
  } catch (const net::NetworkError& e) {
    const char* sensor = port == Port::ahat ? "AHAT" : port == Port::vlc_left_front ? "VLC left-front" : port == Port::pv ? "PV" : "VLC right-front";
    throw net::NetworkError(std::string("the ") + sensor + " calibration (" + std::to_string(floats * 4) + " bytes): " + e.what());
  }
}

VlcUprightCamera fetchVlcCamera(const Hl2ssSourceOptions& options, Port port) {
  return uprightCamera(decodeVlcCalibration(fetchCalibration(options, port, kVlcCalibrationFloats)), port);
}

void setVlcRig(Hl2ssRig& rig, const VlcUprightCamera& left, const VlcUprightCamera& right) {
  rig.holo_from_stereo_left = left.camera_from_rig.inverse();
  rig.right_from_left = right.camera_from_rig * left.camera_from_rig.inverse();
}

}  // namespace

Hl2ssDeviceInfo fetchHl2ssDeviceInfo(const Hl2ssSourceOptions& options) {
  Hl2ssDeviceInfo info;
  info.utc_offset_ticks = fetchUtcOffset(options);
  if (options.ahat) {
    info.ahat = decodeAhatCalibration(fetchCalibration(options, Port::ahat, kAhatCalibrationFloats));
    info.rig.holo_from_tof = cameraFromRig(*info.ahat).inverse();
  }
  if (options.vlc) {
    info.vlc_left = fetchVlcCamera(options, Port::vlc_left_front);
    info.vlc_right = fetchVlcCamera(options, Port::vlc_right_front);
    setVlcRig(info.rig, *info.vlc_left, *info.vlc_right);
  }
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
  Channel(std::string n, Port p, std::vector<std::uint8_t> r, bool on, double backoff)
      : name(n), port(p), request(std::move(r)), status{n, on ? "connecting" : "off", on ? "not connected yet" : "not asked for", 0, 0, 0, 0, std::nullopt, std::nullopt}, backoff_s(backoff) {}
  std::string name;
  Port port;
  std::vector<std::uint8_t> request;
  Hl2ssStreamStatus status;
  double backoff_s = 0;
  bool calibrated = false;
  VideoProfile profile = VideoProfile::raw;
  std::unique_ptr<VideoDecoder> decoder;  // an H.26x stream's, new with each connection (its first unit a key frame)
  net::TcpStream connection;
  std::unique_ptr<PacketAssembler> assembler;
  std::uint64_t sequence = 0;
  std::deque<double> offsets_ms;
};

struct Hl2ssSource::VlcHalf {
  sensors::FrameHeader header;
  std::uint64_t ticks = 0;
  sensors::ImageU8 image;  // upright
  FramePose pose;
};

Hl2ssSource::Hl2ssSource(Hl2ssSourceOptions options) : options_(std::move(options)), stepped_clock_(static_cast<bool>(options_.clock_ns)) {
  if (!options_.clock_ns) options_.clock_ns = steadyNs;
  if (!(options_.stall_s > 0)) throw InvalidInput("hl2ss: stall_s must be positive");
  if (!options_.ahat && !options_.vlc) throw InvalidInput("hl2ss: no sensor asked for (ahat, vlc or both)");
  if (!(options_.vlc_pair_tolerance_s >= 0)) throw InvalidInput("hl2ss: vlc_pair_tolerance_s must not be negative");
  const double b = options_.first_backoff_s;
  AhatRequest ahat;  // data with pose
  ahat.profile_ab = options_.ahat_profile;
  ahat.bitrate = requestBitrate(ahat.profile_ab, kAhatWidth, kAhatHeight, 45, 16);
  ahat_ = std::make_unique<Channel>("ahat", Port::ahat, encodeRequest(ahat), options_.ahat, b);
  VlcRequest vlc;
  vlc.profile = options_.vlc_profile;
  vlc.bitrate = requestBitrate(vlc.profile, kVlcWidth, kVlcHeight, 30, 1);
  vlc_left_ = std::make_unique<Channel>("vlc left-front", Port::vlc_left_front, encodeRequest(vlc), options_.vlc, b);
  vlc_right_ = std::make_unique<Channel>("vlc right-front", Port::vlc_right_front, encodeRequest(vlc), options_.vlc, b);
  PvRequest pv;
  pv.width = options_.pv_width;
  pv.height = options_.pv_height;
  pv.framerate = options_.pv_framerate;
  pv.profile = options_.pv_profile;
  pv.bitrate = requestBitrate(pv.profile, pv.width, pv.height, pv.framerate, 1);
  pv_ = std::make_unique<Channel>("pv", Port::pv, encodeRequest(pv), options_.pv, b);
  ahat_->profile = ahat.profile_ab;
  vlc_left_->profile = vlc_right_->profile = vlc.profile;
  pv_->profile = pv.profile;
  voice_ = std::make_unique<Channel>("voice", Port::voice_input, std::vector<std::uint8_t>{}, options_.voice, b);
}

Hl2ssSource::~Hl2ssSource() { stopAndJoin(); }

std::vector<sensors::StreamInfo> Hl2ssSource::streams() const {
  std::vector<sensors::StreamInfo> streams;
  if (options_.ahat) streams.push_back({"tof", sensors::StreamKind::tof, 45.0});
  if (options_.vlc) streams.push_back({"stereo_ir", sensors::StreamKind::stereo_ir, 30.0});
  if (options_.pv) streams.push_back({"pv", sensors::StreamKind::color, static_cast<double>(options_.pv_framerate)});
  streams.push_back({"headset", sensors::StreamKind::pose, options_.ahat ? 45.0 : 30.0});
  if (options_.voice) streams.push_back({"voice", sensors::StreamKind::event, 0.0});
  return streams;
}

std::int64_t Hl2ssSource::now() const { return options_.clock_ns(); }
std::int64_t Hl2ssSource::stallNs() const { return std::llround(options_.stall_s * 1e9); }

std::vector<Hl2ssSource::Channel*> Hl2ssSource::sensorChannels() const {
  std::vector<Channel*> channels;
  if (options_.ahat) channels.push_back(ahat_.get());
  if (options_.vlc) channels.insert(channels.end(), {vlc_left_.get(), vlc_right_.get()});
  if (options_.pv) channels.push_back(pv_.get());
  return channels;
}

std::vector<Hl2ssStreamStatus> Hl2ssSource::statuses() const {
  std::lock_guard lock(mutex_);
  return statusesLocked();
}

bool Hl2ssSource::waitForStatuses(const std::function<bool(const std::vector<Hl2ssStreamStatus>&)>& done, double timeout_s) const {
  std::unique_lock lock(mutex_);
  return changed_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return done(statusesLocked()); });
}

bool Hl2ssSource::waitForRig(const std::function<bool(const Hl2ssRig&)>& done, double timeout_s) const {
  std::unique_lock lock(mutex_);
  return changed_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return done(rig_); });
}

std::vector<Hl2ssStreamStatus> Hl2ssSource::statusesLocked() const {
  std::vector<Hl2ssStreamStatus> out;
  for (const Channel* c : sensorChannels()) {
    Hl2ssStreamStatus s = c->status;
    // Judged now, not when the loop last looked: a stalled stream is lost the moment stall_s has passed.
    if (s.status == "ok" && s.last_packet_ns && now() - *s.last_packet_ns >= stallNs()) {
      s.status = "lost";
      s.reason = "no frame for " + std::to_string((now() - *s.last_packet_ns) / 1'000'000) + " ms";
    }
    out.push_back(std::move(s));
  }
  if (options_.voice) out.push_back(voice_->status);
  return out;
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

Hl2ssRig Hl2ssSource::rig() const {
  std::lock_guard lock(mutex_);
  return rig_;
}

std::optional<std::uint64_t> Hl2ssSource::utcOffsetTicks() const {
  std::lock_guard lock(mutex_);
  return utc_offset_ticks_;
}

std::uint64_t Hl2ssSource::unpairedVlcFrames() const {
  std::lock_guard lock(pair_mutex_);
  return unpaired_;
}

void Hl2ssSource::setStatus(Channel& c, const std::string& status, const std::string& reason) {
  const StatusChange change(*this);
  c.status.status = status;
  c.status.reason = reason;
}

void Hl2ssSource::configureClock() {
  const std::lock_guard once(clock_mutex_);
  {
    std::lock_guard lock(mutex_);
    if (utc_offset_ticks_) return;
  }
  const std::uint64_t offset = fetchUtcOffset(options_);
  const StatusChange change(*this);
  utc_offset_ticks_ = offset;
  steady_minus_unix_ns_ = steadyNs() - unixNs();
}

void Hl2ssSource::calibrate(Channel& c) {
  configureClock();
  if (c.port == Port::pv) {
    // Each frame carries its focal length and principal point (autofocus moves them); the distortion is the
    // calibration's, asked with the subsystem running (it answers nothing otherwise).
    startPvSubsystem(options_);
    const PvCalibration calibration = decodePvCalibration(
        fetchCalibration(options_, Port::pv, kPvCalibrationFloats, pvCalibrationRequest(options_.pv_width, options_.pv_height, options_.pv_framerate)));
    const StatusChange change(*this);
    pv_distortion_ = pvDistortionOf(calibration);
    return;
  }
  if (c.port == Port::ahat) {
    const AhatCalibration calibration = decodeAhatCalibration(fetchCalibration(options_, Port::ahat, kAhatCalibrationFloats));
    auto map = std::make_shared<const sensors::UnprojectionMap>(ahatUnprojection(calibration));
    const StatusChange change(*this);
    ahat_map_ = std::move(map);
    rig_.holo_from_tof = cameraFromRig(calibration).inverse();
    return;
  }
  auto camera = std::make_shared<const VlcUprightCamera>(fetchVlcCamera(options_, c.port));
  const StatusChange change(*this);
  const std::size_t side = c.port == Port::vlc_left_front ? 0 : 1;
  vlc_camera_[side] = std::move(camera);
  if (vlc_camera_[0] && vlc_camera_[1]) setVlcRig(rig_, *vlc_camera_[0], *vlc_camera_[1]);
}

void Hl2ssSource::open(Channel& c) {
  if (c.port == Port::pv) startPvSubsystem(options_);  // the PV stream answers only once the subsystem runs
  c.connection = net::TcpStream::connect(options_.host, portOf(options_, c.port), options_.connect_timeout_s);
  c.connection.sendAll(c.request, options_.connect_timeout_s);
  c.assembler = std::make_unique<PacketAssembler>(true, "hl2ss " + c.name);
  c.decoder = isH26x(c.profile) ? std::make_unique<VideoDecoder>(c.profile) : nullptr;
  const StatusChange change(*this);
  ++c.status.connections;
  c.status.status = "connecting";
  c.status.reason = "connected, waiting for a frame";
  c.status.last_packet_ns = now();  // the stall clock starts at the connection
}

void Hl2ssSource::waitBackoff(Channel& c, std::stop_token stop) {
  if (stepped_clock_) {
    // The backoff in the test's time: a reconnection never comes before the clock says (5 ms looks, as it does not
    // move on its own).
    const std::int64_t until = now() + static_cast<std::int64_t>(c.backoff_s * 1e9);
    while (!stop.stop_requested() && now() < until) pause(stop, 0.005);
  } else {
    pause(stop, c.backoff_s);
  }
  c.backoff_s = std::min(c.backoff_s * 2, options_.max_backoff_s);
}

Hl2ssSource::FramePose Hl2ssSource::framePose(const StreamPacket& packet) {
  FramePose pose{std::nullopt, "ok"};
  try {
    if (packet.pose) pose.world_from_rig = worldFromRig(*packet.pose);
    if (!pose.world_from_rig) pose.status = "not_located";
  } catch (const InvalidInput&) {
    pose.status = "bad_frame";
  }
  return pose;
}

sensors::FrameHeader Hl2ssSource::noteFrame(Channel& c, std::uint64_t timestamp_ticks, const FramePose& pose) {
  // The status first: whoever has the frame sees the stream's state as of it.
  const StatusChange change(*this);
  const sensors::FrameHeader header{c.sequence++, static_cast<std::int64_t>(timestamp_ticks) * 100,
                                    unixNanosecondsOfTicks(timestamp_ticks, *utc_offset_ticks_) + steady_minus_unix_ns_};
  ++c.status.frames;
  c.status.status = "ok";
  c.status.reason.clear();
  if (pose.status != "ok") ++c.status.not_located;
  c.status.last_packet_ns = now();
  c.offsets_ms.push_back(static_cast<double>(*c.status.last_packet_ns - header.host_time_ns) * 1e-6);
  if (c.offsets_ms.size() > kOffsetWindow) c.offsets_ms.pop_front();
  c.status.clock_offset_ms = *std::min_element(c.offsets_ms.begin(), c.offsets_ms.end());
  c.backoff_s = options_.first_backoff_s;  // a working stream resets the backoff
  return header;
}

void Hl2ssSource::handleAhat(Channel& c, const StreamPacket& packet) {
  // Throws InvalidInput: a bad packet. A coded stream's unit without a picture to show is skipped.
  std::optional<AhatFrame> frame;
  if (!c.decoder) {
    frame = decodeAhatRawPayload(packet.payload);
  } else {
    const AhatCodedPayload coded = splitAhatCodedPayload(packet.payload);
    if (const auto picture = c.decoder->decode(coded.access_unit)) frame = ahatFrameOfPicture(*picture, coded.sensor_ticks);
  }
  if (!frame) return;
  const FramePose pose = framePose(packet);
  const sensors::FrameHeader header = noteFrame(c, packet.timestamp_ticks, pose);
  noteRigPose(packet.timestamp_ticks, pose);
  std::shared_ptr<const sensors::UnprojectionMap> map;
  {
    std::lock_guard lock(mutex_);
    map = ahat_map_;
  }
  // The pose first: the trackers anchor the frame with the head pose at its instant, which is this one.
  publish("headset", std::make_shared<sensors::Frame>(
                         sensors::PoseRecord{header, "anchor", "holo", pose.world_from_rig.value_or(geometry::Rigid3()), pose.status, 0}));
  publish("tof", std::make_shared<sensors::Frame>(tofFrameOf(std::move(*frame), map, header)));
}

void Hl2ssSource::handleVlc(Channel& c, const StreamPacket& packet) {
  // Throws InvalidInput: a bad packet. A coded stream's unit without a picture to show is skipped.
  const std::optional<VlcFrame> frame = c.decoder ? decodeVlcCodedPayload(packet.payload, *c.decoder) : decodeVlcRawPayload(packet.payload);
  if (!frame) return;
  const std::size_t side = c.port == Port::vlc_left_front ? 0 : 1;
  std::shared_ptr<const VlcUprightCamera> camera;
  {
    std::lock_guard lock(mutex_);
    camera = vlc_camera_[side];
  }
  VlcHalf half;
  half.image = uprightImage(frame->image, *camera);
  half.pose = framePose(packet);
  half.ticks = packet.timestamp_ticks;
  half.header = noteFrame(c, packet.timestamp_ticks, half.pose);
  pairVlc(side, std::move(half));
}

// Each side keeps its latest frame; a partner within the tolerance makes a pair, an older frame that cannot pair any
// more (timestamps only grow) is dropped.
void Hl2ssSource::pairVlc(std::size_t side, VlcHalf half) {
  const std::lock_guard lock(pair_mutex_);
  if (pending_[side]) ++unpaired_;  // its partner never came
  pending_[side] = std::make_unique<VlcHalf>(std::move(half));
  const std::unique_ptr<VlcHalf>& other = pending_[1 - side];
  if (!other) return;
  const std::uint64_t a = pending_[0]->ticks, b = pending_[1]->ticks;
  const auto gap_ticks = static_cast<double>(a > b ? a - b : b - a);
  if (gap_ticks > options_.vlc_pair_tolerance_s * kTicksPerSecond) {
    pending_[a < b ? 0 : 1].reset();
    ++unpaired_;
    return;
  }
  VlcHalf left = std::move(*pending_[0]), right = std::move(*pending_[1]);
  pending_[0].reset();
  pending_[1].reset();
  std::shared_ptr<const VlcUprightCamera> left_camera, right_camera;
  Hl2ssRig rig;
  {
    std::lock_guard status_lock(mutex_);
    left_camera = vlc_camera_[0];
    right_camera = vlc_camera_[1];
    rig = rig_;
  }
  sensors::StereoIrFrame stereo;
  stereo.header = left.header;
  stereo.header.sequence = pair_sequence_++;
  stereo.left = std::move(left.image);
  stereo.right = std::move(right.image);
  stereo.left_intrinsics = left_camera->intrinsics;
  stereo.right_intrinsics = right_camera->intrinsics;
  stereo.right_from_left = *rig.right_from_left;
  // Without the AHAT the left camera's frames carry the headset's pose, published first as the AHAT's are.
  if (!options_.ahat) noteRigPose(left.ticks, left.pose);
  if (!options_.ahat)
    publish("headset", std::make_shared<sensors::Frame>(sensors::PoseRecord{
                           stereo.header, "anchor", "holo", left.pose.world_from_rig.value_or(geometry::Rigid3()), left.pose.status, 0}));
  publish("stereo_ir", std::make_shared<sensors::Frame>(std::move(stereo)));
}

void Hl2ssSource::handlePv(Channel& c, const StreamPacket& packet) {
  // Throws InvalidInput: a bad packet. A coded stream's unit without a picture to show is skipped.
  std::optional<PvFrame> frame = c.decoder ? decodePvCodedPayload(packet.payload, *c.decoder) : decodePvRawPayload(packet.payload);
  if (!frame) return;
  FramePose pose{std::nullopt, "ok"};
  try {
    if (packet.pose) pose.world_from_rig = worldFromPv(*packet.pose);  // the PV camera's own, not the rig's
    if (!pose.world_from_rig) pose.status = "not_located";
  } catch (const InvalidInput&) {
    pose.status = "bad_frame";
  }
  const sensors::FrameHeader header = noteFrame(c, packet.timestamp_ticks, pose);
  if (pose.world_from_rig) placePv(packet.timestamp_ticks, *pose.world_from_rig);
  std::array<double, 5> distortion;
  {
    std::lock_guard lock(mutex_);
    distortion = pv_distortion_;
  }
  publish("pv", std::make_shared<sensors::Frame>(colorFrameOf(std::move(*frame), header, distortion)));
}

namespace {
constexpr std::uint64_t kRigPoseHistoryTicks = kTicksPerSecond;
constexpr std::uint64_t kMaxBracketTicks = kTicksPerSecond / 20;  // the rig's poses around a PV frame: 50 ms apart at most
constexpr std::size_t kPvPlacementFrames = 10;

}  // namespace

void Hl2ssSource::noteRigPose(std::uint64_t ticks, const FramePose& pose) {
  if (!options_.pv || !pose.world_from_rig) return;
  std::lock_guard lock(mutex_);
  rig_poses_.emplace_back(ticks, *pose.world_from_rig);
  while (!rig_poses_.empty() && rig_poses_.front().first + kRigPoseHistoryTicks < ticks) rig_poses_.pop_front();
}

// One frame's placement of the PV camera on the rig: the rig's pose interpolated to the frame's time between the two
// located poses around it; the mean of the first frames' is the rig's holo_from_pv.
void Hl2ssSource::placePv(std::uint64_t ticks, const geometry::Rigid3& world_from_pv) {
  const StatusChange change(*this);
  if (rig_.holo_from_pv) return;
  const auto after = std::find_if(rig_poses_.begin(), rig_poses_.end(), [&](const auto& p) { return p.first >= ticks; });
  if (after == rig_poses_.end() || after == rig_poses_.begin()) return;  // the rig's pose after it has not come yet
  const auto before = std::prev(after);
  if (after->first - before->first > kMaxBracketTicks) return;
  const double f = after->first == before->first ? 0.0 : static_cast<double>(ticks - before->first) / static_cast<double>(after->first - before->first);
  const geometry::Rigid3 world_from_rig = geometry::interpolate(before->second, after->second, f);
  pv_placements_.push_back(world_from_rig.inverse() * world_from_pv);
  if (pv_placements_.size() == kPvPlacementFrames) rig_.holo_from_pv = geometry::meanPose(pv_placements_);
}

void Hl2ssSource::receive(Channel& c, std::stop_token stop) {
  std::vector<std::uint8_t> buffer(1 << 20);
  while (!stop.stop_requested()) {
    const std::size_t n = c.connection.receiveSome(buffer, kPollS);  // throws NetworkError when closed
    if (n > 0) {
      c.assembler->append(std::span(buffer).first(n));  // throws InvalidInput: out of step
      while (auto packet = c.assembler->next()) {
        try {
          if (c.port == Port::ahat) handleAhat(c, *packet);
          else if (c.port == Port::pv) handlePv(c, *packet);
          else handleVlc(c, *packet);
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
    if (now() - last >= stallNs())
      throw net::NetworkError("no frame for " + std::to_string((now() - last) / 1'000'000) + " ms");
  }
}

// One sensor stream: calibrated once, then opened and read until stopped, reopened with backoff when it fails.
void Hl2ssSource::runStream(Channel& c, std::stop_token stop) {
  while (!stop.stop_requested()) {
    try {
      if (!c.calibrated) {
        calibrate(c);
        c.calibrated = true;
      }
      open(c);
      receive(c, stop);
    } catch (const InvalidInput& e) {  // a calibration or a stream out of step
      setStatus(c, c.calibrated ? "bad_packet" : "bad_calibration", e.what());
    } catch (const net::NetworkError& e) {
      setStatus(c, "lost", e.what());
    }
    c.connection.close();
    if (!stop.stop_requested()) waitBackoff(c, stop);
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
  std::vector<std::jthread> threads;  // stopped and joined as run returns
  for (Channel* c : sensorChannels()) threads.emplace_back([this, c](std::stop_token s) { runStream(*c, s); });
  if (options_.voice) threads.emplace_back([this](std::stop_token s) { runVoice(s); });
  while (!stop.stop_requested()) pause(stop, 3600);
}

}  // namespace hipnav::devices::hl2ss
