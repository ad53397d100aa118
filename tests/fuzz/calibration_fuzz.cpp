// Fuzz target for the calibration files the navigation reads: JSON text as a rig calibration file
// (hipnav-rig-calibration), a recording's metadata calibration block and a drill calibration file.
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "base/error.h"
#include "base/json_reader.h"
#include "navigation/calibration.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  nlohmann::json root;
  try {
    root = hipnav::parseJsonText(text, "fuzz.json");
  } catch (const hipnav::Error&) {
    return 0;
  }
  try {
    hipnav::navigation::parseRigCalibrationUpdate(root, "fuzz.json");
  } catch (const hipnav::Error&) {
  }
  try {
    hipnav::navigation::parseRigCalibration(root, "fuzz.json");
  } catch (const hipnav::Error&) {
  }
  try {
    hipnav::navigation::parseDrillCalibration(root, "fuzz.json");
  } catch (const hipnav::Error&) {
  }
  return 0;
}
