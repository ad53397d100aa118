// Reading and writing the hand-eye JSON files.
#include "robot/hand_eye_io.h"

#include <nlohmann/json.hpp>

#include "base/error.h"
#include "base/json_reader.h"
#include "base/log.h"
#include "geometry/pose_json.h"

namespace hipnav::robot {
namespace {

constexpr const char* kPairsFormat = "hipnav-hand-eye-pairs";
constexpr const char* kCalibrationFormat = "hipnav-hand-eye-calibration";
constexpr double kDeg = 3.14159265358979323846 / 180;

void checkHeader(const JsonObjectReader& r, const char* format, int version) {
  if (const std::string f = r.string("format"); f != format) r.fail("format", "expected \"" + std::string(format) + "\", found \"" + f + "\"");
  if (const int v = r.integer("version"); v < 1 || v > version)
    r.fail("version", "unsupported version " + std::to_string(v) + " (this build reads 1 to " + std::to_string(version) + ")");
}

}  // namespace

HandEyePairsFile loadHandEyePairs(const std::filesystem::path& file) {
  const std::string name = file.string();
  const nlohmann::json root = readJsonFile(file);
  const JsonObjectReader r(root, name);
  checkHeader(r, kPairsFormat, kHandEyePairsVersion);
  HandEyePairsFile data;
  const nlohmann::json& pairs = r.array("pairs");
  for (size_t i = 0; i < pairs.size(); ++i) {
    const JsonObjectReader p(pairs[i], name, "pairs[" + std::to_string(i) + "]");
    HandEyePair pair;
    pair.base_from_ee = geometry::readRowMajorPose(p.array("base_from_ee"), name, p.fieldPath("base_from_ee"));
    pair.cam_from_marker = geometry::readRowMajorPose(p.array("cam_from_marker"), name, p.fieldPath("cam_from_marker"));
    for (const auto& key : p.unreadKeys()) log::warning(name + ": " + key + ": unknown field (ignored)");
    data.pairs.push_back(pair);
  }
  if (auto truth = r.optionalObject("truth")) {
    if (truth->has("ee_from_cam"))
      data.truth_ee_from_cam = geometry::readRowMajorPose(truth->array("ee_from_cam"), name, truth->fieldPath("ee_from_cam"));
    if (truth->has("base_from_marker"))
      data.truth_base_from_marker =
          geometry::readRowMajorPose(truth->array("base_from_marker"), name, truth->fieldPath("base_from_marker"));
  }
  r.string("comment", "");
  for (const auto& key : r.unreadKeys()) log::warning(name + ": " + key + ": unknown field (ignored)");
  return data;
}

void saveHandEyePairs(const HandEyePairsFile& data, const std::filesystem::path& file) {
  nlohmann::json pairs = nlohmann::json::array();
  for (const HandEyePair& pair : data.pairs)
    pairs.push_back({{"base_from_ee", geometry::rowMajorJson(pair.base_from_ee)},
                     {"cam_from_marker", geometry::rowMajorJson(pair.cam_from_marker)}});
  nlohmann::json root = {{"format", kPairsFormat}, {"version", kHandEyePairsVersion}, {"pairs", pairs}};
  if (data.truth_ee_from_cam || data.truth_base_from_marker) {
    nlohmann::json truth = nlohmann::json::object();
    if (data.truth_ee_from_cam) truth["ee_from_cam"] = geometry::rowMajorJson(*data.truth_ee_from_cam);
    if (data.truth_base_from_marker) truth["base_from_marker"] = geometry::rowMajorJson(*data.truth_base_from_marker);
    root["truth"] = truth;
  }
  writeJsonFile(file, root);
}

void saveHandEyeCalibration(const HandEyeResult& r, const std::string& source, const std::filesystem::path& file,
                            const std::optional<geometry::CalibrationSigma>& predicted,
                            const std::optional<geometry::CalibrationSigma>& colour_chain) {
  nlohmann::json j = {{"format", kCalibrationFormat},
                       {"version", kHandEyeCalibrationVersion},
                       {"ee_from_cam", geometry::rowMajorJson(r.ee_from_cam)},
                       {"base_from_marker", geometry::rowMajorJson(r.base_from_marker)},
                       {"method", handEyeMethodName(r.method)},
                       {"refined", r.refined},
                       {"pairs", r.pairs},
                       {"rms_mm", r.rms_mm},
                       {"max_mm", r.max_mm},
                       {"rms_deg", r.rms_rad / kDeg},
                       {"max_deg", r.max_rad / kDeg},
                       {"rotation_spread_deg", r.rotation_spread_rad / kDeg},
                       {"axis_spread_deg", r.axis_spread_rad / kDeg},
                       {"source", source}};
  if (predicted) j["predicted_error"] = {{"mm", predicted->mm}, {"deg", predicted->deg}};
  if (colour_chain) j["colour_chain_error"] = {{"mm", colour_chain->mm}, {"deg", colour_chain->deg}};
  writeJsonFile(file, j);
}

geometry::Rigid3 loadHandEyeCalibration(const std::filesystem::path& file) {
  const std::string name = file.string();
  const nlohmann::json root = readJsonFile(file);
  const JsonObjectReader r(root, name);
  checkHeader(r, kCalibrationFormat, kHandEyeCalibrationVersion);
  return geometry::readRowMajorPose(r.array("ee_from_cam"), name, "ee_from_cam");
}

std::optional<geometry::CalibrationSigma> loadHandEyePredictedError(const std::filesystem::path& file, const char* field) {
  const std::string name = file.string();
  const nlohmann::json root = readJsonFile(file);
  const JsonObjectReader r(root, name);
  checkHeader(r, kCalibrationFormat, kHandEyeCalibrationVersion);
  const auto e = r.optionalObject(field);
  if (!e) return std::nullopt;
  const geometry::CalibrationSigma sigma{e->number("mm"), e->number("deg")};
  if (!(sigma.mm >= 0 && sigma.mm <= 100)) e->fail("mm", "must be in [0, 100]");
  if (!(sigma.deg >= 0 && sigma.deg <= 20)) e->fail("deg", "must be in [0, 20]");
  return sigma;
}

}  // namespace hipnav::robot
