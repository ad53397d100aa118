// Fuzz target for what hipnav itself parses on the OpenNI2 path: the simulator camera's URI (its keys and
// percent-encoding) and the depth camera's calibration file. The input's first byte picks the parser.
#include <cstddef>
#include <cstdint>
#include <string>

#include "base/error.h"
#include "devices/openni2/sim_driver/sim_camera.h"
#include "devices/openni2/source.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  try {
    if (data[0] % 2 == 0) {
      const auto uri = hipnav::devices::openni2::parseSimCameraUri(std::string(hipnav::devices::openni2::kSimUriScheme) + text);
      (void)uri;
    } else {
      const auto calibration = hipnav::devices::openni2::parseDepthCameraCalibration(text, "fuzz");
      (void)calibration;
    }
  } catch (const hipnav::Error&) {
  }
  return 0;
}
