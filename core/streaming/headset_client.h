// The headset's side of the OpenIGTLink stream: connects, reads messages with the same checked reader as the
// server, gathers each update's poses and state, and sends commands. Used by hipnav-headset, tests and benchmarks.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>

#include "geometry/rigid3.h"
#include "streaming/igtl_codec.h"
#include "streaming/update.h"

namespace hipnav::streaming {

// One update as the headset sees it: the GuidanceState STRING with the TRANSFORMs that came before it.
struct HeadsetUpdate {
  StreamUpdate state;                           // from the GuidanceState JSON (poses filled from the transforms)
  std::map<std::string, Eigen::Matrix4d> transforms;  // by device name (FemurToAnchor, ...)
  std::size_t tracking_elements = 0;            // in the TDATA message of the update
  int header_version = 1;                       // the highest of its messages' (2: protocol 3)
  std::map<std::string, IgtlMetadata> metadata;  // protocol 3: each message's, by device name
};

class HeadsetClient {
 public:
  HeadsetClient() = default;
  ~HeadsetClient();
  HeadsetClient(const HeadsetClient&) = delete;
  HeadsetClient& operator=(const HeadsetClient&) = delete;

  // Connects to an IPv4 address or host name; returns the reason on failure (a run-time outcome, not an error).
  std::optional<std::string> connect(const std::string& host, int port, double timeout_s = 5.0);
  bool connected() const { return fd_ >= 0; }
  const std::string& lastError() const { return error_; }

  // The next message within timeout_s (0: only what has arrived), or nullopt (timeout, or closed: see connected()).
  std::optional<IgtlMessage> receive(double timeout_s);
  // The next complete update; models, replies and other messages seen on the way are kept below.
  std::optional<HeadsetUpdate> receiveUpdate(double timeout_s);
  // Sends a STRING "Command" message (blocking until written or failed), in the framing set (protocol 1 by
  // default; a server answers a client that speaks protocol 3 in it).
  bool send(const std::string& command);
  void setFraming(IgtlFraming framing) { framing_ = framing; }
  void close();

  std::size_t modelsReceived() const { return models_; }
  std::map<std::string, std::size_t> modelPoints() const { return model_points_; }
  // The POLYDATA models by device name (FemurModel, ArrowModel), as received.
  const std::map<std::string, model::TriangleMesh>& models() const { return meshes_; }
  // CommandReply texts in arrival order (read them and clear as you like).
  std::vector<std::string>& replies() { return replies_; }

 private:
  int fd_ = -1;
  IgtlFraming framing_ = IgtlFraming::v1;
  MessageReader reader_{ReaderLimits{.max_body_bytes = 64u << 20, .max_string_bytes = 1u << 16, .decode_meshes = true}};
  std::map<std::string, model::TriangleMesh> meshes_;
  std::string error_;
  std::size_t models_ = 0;
  std::map<std::string, std::size_t> model_points_;
  std::vector<std::string> replies_;
  HeadsetUpdate building_;
};

}  // namespace hipnav::streaming
