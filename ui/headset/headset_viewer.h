// The headset viewer's window: the hologram-equivalent view of what the stream carries.
#pragma once

#include <string>
#include <vector>

#include "streaming/headset_client.h"

namespace hipnav::headset {

struct ViewerOptions {
  std::string host;        // connected to once the window is up (a window still being made reads nothing, and the
  int port = 0;            // server drops a client that takes no byte for its stall timeout)
  std::vector<std::string> commands;  // sent once connected (after the pairing code)
  std::string server;      // "host:port", shown
  std::string pair_code;   // sent with 'p' (and once at start when given)
  std::string screenshot;  // PNG: written after `count` updates, then the viewer exits (tests, docs)
  long count = 0;          // with screenshot
  int width = 960, height = 720;
};

// Opens the VTK window, connects the (unconnected) client, and runs until the window is closed (or the screenshot is
// written). Returns the exit code (1: the connection failed or ended before `count` updates).
int runViewer(streaming::HeadsetClient& client, const ViewerOptions& options);

}  // namespace hipnav::headset
