// Fuzz target for the post-operative measurements readers (CSV and JSON, the same bytes through both).
#include <cstddef>
#include <cstdint>
#include <string>

#include "base/error.h"
#include "evaluation/measurements.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    hipnav::evaluation::parseMeasurementsCsv(text, "fuzz.csv");
  } catch (const hipnav::Error&) {
  }
  try {
    hipnav::evaluation::parseMeasurementsJson(text, "fuzz.json");
  } catch (const hipnav::Error&) {
  }
  return 0;
}
