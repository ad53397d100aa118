// Hand-eye files: the calibration pairs ("hipnav-hand-eye-pairs", version 1) and the calibration result
// ("hipnav-hand-eye-calibration", version 1). Poses are 16 numbers, the 4x4 matrix row-major in mm. See
// docs/robot.md for the formats with examples.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "geometry/pose_covariance.h"
#include "robot/hand_eye.h"

namespace hipnav::robot {

constexpr int kHandEyePairsVersion = 1;
constexpr int kHandEyeCalibrationVersion = 1;

struct HandEyePairsFile {
  std::vector<HandEyePair> pairs;
  // Written by the simulator only: the true ee_from_cam and base_from_marker (for error reports, never used by the
  // calibration).
  std::optional<geometry::Rigid3> truth_ee_from_cam;
  std::optional<geometry::Rigid3> truth_base_from_marker;
};

// Throws FileError, or FormatError naming the field (a wrong "format", a newer "version", a bad pose).
HandEyePairsFile loadHandEyePairs(const std::filesystem::path& file);
// Throws FileError.
void saveHandEyePairs(const HandEyePairsFile& data, const std::filesystem::path& file);
// The result with its residuals and, when known, its predicted error (1 sigma, "predicted_error"); `source` names
// the pairs file or the recording. Throws FileError.
// From a colour camera's views, `colour_chain` is the error of ee_from_cam * cam_from_cam_rgb alone
// ("colour_chain_error", see navigation/hand_eye_views.h).
void saveHandEyeCalibration(const HandEyeResult& result, const std::string& source, const std::filesystem::path& file,
                            const std::optional<geometry::CalibrationSigma>& predicted = std::nullopt,
                            const std::optional<geometry::CalibrationSigma>& colour_chain = std::nullopt);
// The ee_from_cam of a calibration file, and its predicted error when the file states one. Throw FileError or
// FormatError.
geometry::Rigid3 loadHandEyeCalibration(const std::filesystem::path& file);
std::optional<geometry::CalibrationSigma> loadHandEyePredictedError(const std::filesystem::path& file,
                                                                    const char* field = "predicted_error");

}  // namespace hipnav::robot
