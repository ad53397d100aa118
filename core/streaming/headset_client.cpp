// The reference headset connection: blocking connect with a timeout, poll-based receive.
#include "streaming/headset_client.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <chrono>
#include <cstring>

#include "base/error.h"
#include "base/time.h"

namespace hipnav::streaming {

HeadsetClient::~HeadsetClient() { close(); }

void HeadsetClient::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

std::optional<std::string> HeadsetClient::connect(const std::string& host, int port, double timeout_s) {
  close();
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  if (getaddrinfo(host.c_str(), nullptr, &hints, &found) != 0 || !found) return error_ = "cannot resolve '" + host + "'";
  sockaddr_in address{};
  std::memcpy(&address, found->ai_addr, sizeof address);
  freeaddrinfo(found);
  address.sin_port = htons(static_cast<std::uint16_t>(port));
  fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) return error_ = std::string("socket: ") + std::strerror(errno);
  const std::string where = host + ":" + std::to_string(port);
  if (::connect(fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0) {
    if (errno != EINPROGRESS) {
      const std::string why = std::strerror(errno);
      close();
      return error_ = "cannot connect to " + where + ": " + why;
    }
    pollfd p{fd_, POLLOUT, 0};
    if (::poll(&p, 1, static_cast<int>(timeout_s * 1000)) != 1) {
      close();
      return error_ = "cannot connect to " + where + ": timed out";
    }
    int so_error = 0;
    socklen_t len = sizeof so_error;
    getsockopt(fd_, SOL_SOCKET, SO_ERROR, &so_error, &len);
    if (so_error != 0) {
      close();
      return error_ = "cannot connect to " + where + ": " + std::strerror(so_error);
    }
  }
  const int one = 1;
  setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  return std::nullopt;
}

std::optional<IgtlMessage> HeadsetClient::receive(double timeout_s) {
  const TimePoint deadline = Clock::now() + fromMilliseconds(timeout_s * 1000);
  for (;;) {
    ReadResult r = reader_.next();
    if (r.status == ReadStatus::message) return std::move(r.message);
    if (r.status == ReadStatus::rejected) {
      error_ = r.error;
      continue;
    }
    if (r.status == ReadStatus::fatal) {
      error_ = r.error;
      close();
      return std::nullopt;
    }
    if (fd_ < 0) return std::nullopt;
    const double left_ms = std::max(0.0, toMilliseconds(deadline - Clock::now()));
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(std::ceil(left_ms))) <= 0) {
      if (left_ms <= 0) return std::nullopt;
      continue;
    }
    std::uint8_t buffer[65536];
    const ssize_t n = ::recv(fd_, buffer, sizeof buffer, MSG_DONTWAIT);
    if (n == 0) {
      error_ = "the server closed the connection";
      close();
    } else if (n < 0 && errno != EAGAIN && errno != EINTR) {
      error_ = std::string("receive: ") + std::strerror(errno);
      close();
    } else if (n > 0) {
      reader_.feed(buffer, static_cast<std::size_t>(n));
    }
  }
}

std::optional<HeadsetUpdate> HeadsetClient::receiveUpdate(double timeout_s) {
  const TimePoint deadline = Clock::now() + fromMilliseconds(timeout_s * 1000);
  for (;;) {
    std::optional<IgtlMessage> m = receive(std::max(0.0, toSeconds(deadline - Clock::now())));
    if (!m) return std::nullopt;
    if (m->header_version == 2) building_.metadata[m->device_name] = m->metadata;
    building_.header_version = std::max(building_.header_version, m->header_version);
    if (m->type == "POLYDATA") {
      ++models_;
      model_points_[m->device_name] = m->polydata_points;
      if (m->mesh) meshes_[m->device_name] = std::move(*m->mesh);
    } else if (m->type == "TRANSFORM" && m->matrix) {
      building_.transforms[m->device_name] = *m->matrix;
    } else if (m->type == "TDATA") {
      building_.tracking_elements = m->tracking.size();
    } else if (m->type == "STRING" && m->text) {
      if (m->device_name == kReplyName) {
        replies_.push_back(*m->text);
      } else if (m->device_name == kStateName) {
        std::optional<StreamUpdate> state = parseStateJson(*m->text);
        if (!state) {
          error_ = "a GuidanceState that is not the expected JSON";
          building_ = {};
          continue;
        }
        HeadsetUpdate done = std::move(building_);
        building_ = {};
        done.state = std::move(*state);
        const std::pair<const char*, std::optional<geometry::Rigid3>*> poses[] = {
            {kFemurToAnchor, &done.state.anchor_from_femur},
            {kDrillToAnchor, &done.state.anchor_from_drill},
            {kArrowToAnchor, &done.state.anchor_from_arrow}};
        for (const auto& [name, pose] : poses)
          if (auto it = done.transforms.find(name); it != done.transforms.end()) {
            // float32 on the wire: a loose tolerance; a matrix that is no rigid transform leaves the pose absent.
            try {
              *pose = geometry::Rigid3::fromMatrix(it->second, 1e-3);
            } catch (const Error& e) {
              error_ = std::string(name) + ": " + e.what();
            }
          }
        return done;
      }
    }
  }
}

bool HeadsetClient::send(const std::string& command) {
  if (fd_ < 0) return false;
  const Bytes bytes = encodeStringMessage(kCommandName, command, toSeconds(Clock::now().time_since_epoch()), framing_);
  std::size_t sent = 0;
  while (sent < bytes.size()) {
    const ssize_t n = ::send(fd_, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n > 0) {
      sent += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
      pollfd p{fd_, POLLOUT, 0};
      if (::poll(&p, 1, 5000) <= 0) return false;
      continue;
    }
    error_ = std::string("send: ") + std::strerror(errno);
    close();
    return false;
  }
  return true;
}

}  // namespace hipnav::streaming
