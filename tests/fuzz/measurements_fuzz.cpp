// Fuzz target for the post-operative measurements CSV reader.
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
  return 0;
}
