// TCP over POSIX sockets for the device protocols (hl2ss): a connected stream with timeouts and a listener. Every
// call that waits takes its timeout; nothing blocks forever. Failures throw NetworkError with what and where.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "base/error.h"

namespace hipnav::net {

// The peer is unreachable, refused, closed the connection or did not answer in time.
class NetworkError : public Error {
 public:
  explicit NetworkError(const std::string& message) : Error(message) {}
};

class TcpStream {
 public:
  TcpStream() = default;
  explicit TcpStream(int fd, std::string peer);  // takes the connected socket
  ~TcpStream();
  TcpStream(TcpStream&& other) noexcept;
  TcpStream& operator=(TcpStream&& other) noexcept;
  TcpStream(const TcpStream&) = delete;
  TcpStream& operator=(const TcpStream&) = delete;

  // IPv4 address or host name; throws NetworkError (refused, unreachable, timed out).
  static TcpStream connect(const std::string& host, std::uint16_t port, double timeout_s);

  bool isOpen() const { return fd_ >= 0; }
  int fd() const { return fd_; }
  const std::string& peer() const { return peer_; }
  void close();
  // Whether the peer has closed or reset the connection (without reading anything); safe from another thread.
  bool peerClosed() const;
  // Ends both directions without closing the descriptor: safe from another thread while one sends or receives.
  void shutdown();

  // Writes everything or throws (closed, or not writable within timeout_s).
  void sendAll(std::span<const std::uint8_t> bytes, double timeout_s);
  // What has arrived, waiting up to timeout_s for the first byte: 0 bytes on timeout; throws when the peer closed.
  std::size_t receiveSome(std::span<std::uint8_t> buffer, double timeout_s);
  // Exactly n bytes within timeout_s in all, or throws.
  std::vector<std::uint8_t> receiveExactly(std::size_t n, double timeout_s);

 private:
  int fd_ = -1;
  std::string peer_;
};

class TcpListener {
 public:
  // Binds an IPv4 address (port 0: any free port) and listens; throws NetworkError (in use, bad address).
  TcpListener(const std::string& bind_address, std::uint16_t port);
  ~TcpListener();
  TcpListener(const TcpListener&) = delete;
  TcpListener& operator=(const TcpListener&) = delete;

  std::uint16_t port() const { return port_; }
  int fd() const { return fd_; }
  // The next connection within timeout_s, or nothing.
  std::optional<TcpStream> accept(double timeout_s);

 private:
  int fd_ = -1;
  std::uint16_t port_ = 0;
};

}  // namespace hipnav::net
