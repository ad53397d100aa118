// TcpStream, TcpListener: non-blocking sockets waited on with poll(2), so every wait has a deadline.
#include "base/tcp.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>

namespace hipnav::net {
namespace {

int milliseconds(double seconds) { return seconds <= 0 ? 0 : static_cast<int>(std::ceil(seconds * 1000)); }

// Waits for `events` on fd; false on timeout.
bool waitFor(int fd, short events, double timeout_s) {
  pollfd p{fd, events, 0};
  for (;;) {
    const int n = ::poll(&p, 1, milliseconds(timeout_s));
    if (n >= 0) return n == 1;
    if (errno != EINTR) throw NetworkError(std::string("poll: ") + std::strerror(errno));
  }
}

sockaddr_in resolve(const std::string& host, std::uint16_t port) {
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(port);
  if (::inet_pton(AF_INET, host.c_str(), &address.sin_addr) == 1) return address;
  addrinfo hints{}, *found = nullptr;
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_STREAM;
  if (const int e = ::getaddrinfo(host.c_str(), nullptr, &hints, &found); e != 0 || !found)
    throw NetworkError("cannot resolve '" + host + "': " + ::gai_strerror(e));
  address.sin_addr = reinterpret_cast<sockaddr_in*>(found->ai_addr)->sin_addr;
  ::freeaddrinfo(found);
  return address;
}

}  // namespace

TcpStream::TcpStream(int fd, std::string peer) : fd_(fd), peer_(std::move(peer)) {
  const int one = 1;
  ::setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);  // frames and commands go out at once
}

TcpStream::~TcpStream() { close(); }

TcpStream::TcpStream(TcpStream&& other) noexcept : fd_(other.fd_), peer_(std::move(other.peer_)) { other.fd_ = -1; }

TcpStream& TcpStream::operator=(TcpStream&& other) noexcept {
  if (this != &other) {
    close();
    fd_ = other.fd_;
    peer_ = std::move(other.peer_);
    other.fd_ = -1;
  }
  return *this;
}

void TcpStream::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

bool TcpStream::peerClosed() const {
  if (fd_ < 0) return true;
  pollfd p{fd_, POLLRDHUP, 0};
  return ::poll(&p, 1, 0) == 1 && (p.revents & (POLLRDHUP | POLLHUP | POLLERR)) != 0;
}

void TcpStream::shutdown() {
  if (fd_ >= 0) ::shutdown(fd_, SHUT_RDWR);
}

TcpStream TcpStream::connect(const std::string& host, std::uint16_t port, double timeout_s) {
  const std::string where = host + ":" + std::to_string(port);
  const sockaddr_in address = resolve(host, port);
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) throw NetworkError(std::string("socket: ") + std::strerror(errno));
  TcpStream stream(fd, where);
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) != 0) {
    if (errno != EINPROGRESS) throw NetworkError("cannot connect to " + where + ": " + std::strerror(errno));
    if (!waitFor(fd, POLLOUT, timeout_s)) throw NetworkError("cannot connect to " + where + ": timed out");
    int so_error = 0;
    socklen_t length = sizeof so_error;
    ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &so_error, &length);
    if (so_error != 0) throw NetworkError("cannot connect to " + where + ": " + std::strerror(so_error));
  }
  return stream;
}

void TcpStream::sendAll(std::span<const std::uint8_t> bytes, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  for (std::size_t sent = 0; sent < bytes.size();) {
    if (fd_ < 0) throw NetworkError("send to " + peer_ + ": not connected");
    const ssize_t n = ::send(fd_, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n > 0) {
      sent += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)
      throw NetworkError("send to " + peer_ + ": " + std::strerror(errno));
    const double left = std::chrono::duration<double>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0 || !waitFor(fd_, POLLOUT, left)) throw NetworkError("send to " + peer_ + ": timed out");
  }
}

std::size_t TcpStream::receiveSome(std::span<std::uint8_t> buffer, double timeout_s) {
  if (fd_ < 0) throw NetworkError("receive from " + peer_ + ": not connected");
  if (!waitFor(fd_, POLLIN, timeout_s)) return 0;
  for (;;) {
    const ssize_t n = ::recv(fd_, buffer.data(), buffer.size(), MSG_DONTWAIT);
    if (n > 0) return static_cast<std::size_t>(n);
    if (n == 0) throw NetworkError(peer_ + " closed the connection");
    if (errno == EAGAIN || errno == EWOULDBLOCK) return 0;
    if (errno != EINTR) throw NetworkError("receive from " + peer_ + ": " + std::strerror(errno));
  }
}

std::vector<std::uint8_t> TcpStream::receiveExactly(std::size_t n, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  std::vector<std::uint8_t> bytes(n);
  for (std::size_t got = 0; got < n;) {
    const double left = std::chrono::duration<double>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) throw NetworkError("receive from " + peer_ + ": timed out after " + std::to_string(got) + " of " + std::to_string(n) + " bytes");
    try {
      got += receiveSome(std::span(bytes).subspan(got), left);
    } catch (const NetworkError& e) {
      throw NetworkError(std::string(e.what()) + " after " + std::to_string(got) + " of " + std::to_string(n) + " bytes");
    }
  }
  return bytes;
}

TcpListener::TcpListener(const std::string& bind_address, std::uint16_t port) {
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(port);
  if (::inet_pton(AF_INET, bind_address.c_str(), &address.sin_addr) != 1)
    throw NetworkError("'" + bind_address + "' is not an IPv4 address to listen on");
  fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw NetworkError(std::string("socket: ") + std::strerror(errno));
  const int one = 1;
  ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  const std::string where = bind_address + ":" + std::to_string(port);
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&address), sizeof address) != 0 || ::listen(fd_, 8) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd_);
    fd_ = -1;
    throw NetworkError("cannot listen on " + where + ": " + why);
  }
  socklen_t length = sizeof address;
  ::getsockname(fd_, reinterpret_cast<sockaddr*>(&address), &length);
  port_ = ntohs(address.sin_port);
}

TcpListener::~TcpListener() {
  if (fd_ >= 0) ::close(fd_);
}

std::optional<TcpStream> TcpListener::accept(double timeout_s) {
  if (!waitFor(fd_, POLLIN, timeout_s)) return std::nullopt;
  sockaddr_in peer{};
  socklen_t length = sizeof peer;
  const int fd = ::accept4(fd_, reinterpret_cast<sockaddr*>(&peer), &length, SOCK_NONBLOCK | SOCK_CLOEXEC);
  if (fd < 0) return std::nullopt;  // the client gave up in between
  char text[INET_ADDRSTRLEN] = {};
  ::inet_ntop(AF_INET, &peer.sin_addr, text, sizeof text);
  return TcpStream(fd, std::string(text) + ":" + std::to_string(ntohs(peer.sin_port)));
}

}  // namespace hipnav::net
