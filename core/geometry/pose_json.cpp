#include "geometry/pose_json.h"

#include "base/error.h"
#include "base/json_reader.h"

namespace hipnav::geometry {

Rigid3 readRowMajorPose(const nlohmann::json& value, const std::string& file, const std::string& field) {
  if (!value.is_array() || value.size() != 16)
    throw FormatError(file, field, "expected 16 numbers (a 4x4 matrix, row-major, mm)");
  std::array<double, 16> matrix{};
  for (size_t j = 0; j < 16; ++j) matrix[j] = readFiniteNumber(value[j], file, field + "[" + std::to_string(j) + "]");
  try {
    return Rigid3::fromRowMajor(matrix, 1e-4);
  } catch (const InvalidInput& e) {
    throw FormatError(file, field, e.what());
  }
}

nlohmann::json rowMajorJson(const Rigid3& pose) { return pose.rowMajor(); }

}  // namespace hipnav::geometry
