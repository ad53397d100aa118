// Poses in JSON files: 16 numbers, the 4x4 matrix row-major in mm (the format of every hipnav file and truth.jsonl).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "geometry/rigid3.h"

namespace hipnav::geometry {

// Throws FormatError naming `file` and `field` when the value is not 16 finite numbers forming a rigid transform
// (rotation orthonormal within 1e-4, last row 0 0 0 1).
Rigid3 readRowMajorPose(const nlohmann::json& value, const std::string& file, const std::string& field);
nlohmann::json rowMajorJson(const Rigid3& pose);

}  // namespace hipnav::geometry
