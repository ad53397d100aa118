#include "sim/digitizer_study.h"

#include <cmath>
#include <iomanip>
#include <limits>
#include <random>
#include <sstream>

#include "base/error.h"
#include "guidance/guidance.h"

namespace hipnav::sim {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

double parseNumber(const std::string& s, const std::string& text) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(s, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (s.empty() || used != s.size() || !std::isfinite(v))
    throw InvalidInput("drilling group '" + text + "': '" + s + "' is not a number");
  return v;
}

geometry::Rigid3 randomPose(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  std::uniform_real_distribution<double> t(-300, 300);
  const Eigen::Quaterniond q = Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized();
  return {q, Eigen::Vector3d(t(rng), t(rng), t(rng))};
}

}  // namespace

DrillingGroup parseDrillingGroup(const std::string& text) {
  std::vector<std::string> fields;
  std::stringstream in(text);
  for (std::string f; std::getline(in, f, ':');) fields.push_back(f);
  if (fields.size() != 6 || fields[0].empty())
    throw InvalidInput("drilling group '" + text + "': expected NAME:ENTRY_SD_MM:INC_MEAN:INC_SD:VER_MEAN:VER_SD");
  DrillingGroup g{fields[0], parseNumber(fields[1], text), parseNumber(fields[2], text), parseNumber(fields[3], text),
                  parseNumber(fields[4], text), parseNumber(fields[5], text)};
  if (g.entry_sd_mm < 0 || g.inclination_sd_deg < 0 || g.version_sd_deg < 0)
    throw InvalidInput("drilling group '" + text + "': standard deviations cannot be negative");
  // Mean + 4 SD within 30 deg keeps the drawn directions far from the frame's poles, where the angles wrap.
  if (std::abs(g.inclination_mean_deg) + 4 * g.inclination_sd_deg > 30 || std::abs(g.version_mean_deg) + 4 * g.version_sd_deg > 30 ||
      g.entry_sd_mm > 20)
    throw InvalidInput("drilling group '" + text + "': mean + 4 SD beyond 30 deg, or entry SD beyond 20 mm, is not a drilling study");
  return g;
}

std::vector<DrillingGroup> defaultDrillingGroups() {
  // Of the order of the seed's results (about 2 mm and 2 deg), the volunteers a little worse.
  return {{"author", 1.2, 0.0, 1.2, 0.0, 1.3}, {"author+obstacle", 1.3, 0.2, 1.3, -0.2, 1.4}, {"volunteers", 1.6, 0.5, 1.6, 0.4, 1.8}};
}

void DigitizerStudyOptions::validate() const {
  if (groups.empty()) throw InvalidInput("digitizer study: no groups");
  if (trials_per_group < 1 || trials_per_group > 100000) throw InvalidInput("digitizer study: trials per group must be 1..100000");
  if (operators_per_group < 1) throw InvalidInput("digitizer study: at least one operator per group");
  if (!(digitizer_noise_mm >= 0 && digitizer_noise_mm <= 5)) throw InvalidInput("digitizer study: noise must be 0..5 mm");
  if (!(along_depth_mm >= 5)) throw InvalidInput("digitizer study: the second point must be at least 5 mm down the hole");
  if (plan_path.empty()) throw InvalidInput("digitizer study: the plan's path is needed for the trials");
}

DigitizerStudy simulateDigitizerStudy(const plan::Plan& plan, const plan::FemurAnatomy& anatomy, const DigitizerStudyOptions& o) {
  o.validate();
  if (plan.fiducials.size() < 3) throw InvalidInput("digitizer study: the plan has fewer than 3 fiducials to digitize");
  const guidance::GuidanceTarget target = guidance::targetFromPlan(plan);
  const geometry::Rigid3& anatomical = anatomy.femur_from_anatomical;
  // The planned direction's angles in the anatomical frame: with a unit medial component the head-ward direction is
  // (medial, tan version, cot inclination) (plan_proposal.cpp builds plans the same way).
  const double medial_x = anatomy.side == plan::Side::left ? 1.0 : -1.0;
  const Eigen::Vector3d towards_head = anatomy.towardsHead(target.direction);
  const Eigen::Vector3d h = anatomical.inverse().rotate(towards_head);
  if (!(medial_x * h.x() > 1e-6)) throw InvalidInput("digitizer study: the planned direction has no medial component");
  const double inclination0 = std::atan2(1.0, h.z() / (medial_x * h.x())) / kDeg;
  const double version0 = std::atan2(h.y(), medial_x * h.x()) / kDeg;
  const double sense = target.direction.dot(towards_head) > 0 ? 1.0 : -1.0;  // drilling towards or away from the head

  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> unit(0, 1);
  DigitizerStudy study;
  int index = 0;
  for (const DrillingGroup& g : o.groups)
    for (int k = 0; k < o.trials_per_group; ++k) {
      ++index;
      const double du = g.entry_sd_mm * unit(rng), dv = g.entry_sd_mm * unit(rng), dw = 0.3 * g.entry_sd_mm * unit(rng);
      const double d_inc = g.inclination_mean_deg + g.inclination_sd_deg * unit(rng);
      const double d_ver = anatomy.has_condyles ? g.version_mean_deg + g.version_sd_deg * unit(rng) : 0.0;
      const Eigen::Vector3d drilled_h = anatomical.rotate(Eigen::Vector3d(
          medial_x, std::tan((version0 + d_ver) * kDeg), 1.0 / std::tan((inclination0 + d_inc) * kDeg))).normalized();
      const Eigen::Vector3d drilled = sense * drilled_h;
      const Eigen::Vector3d offset = du * target.u + dv * target.v + dw * target.direction;
      const Eigen::Vector3d entry = target.entry_mm + offset;

      KnownErrors known;
      std::ostringstream id;
      id << 'T' << std::setw(4) << std::setfill('0') << index;
      known.trial = id.str();
      known.position_error_mm = offset.norm();
      known.direction_error_deg = std::atan2(drilled.cross(target.direction).norm(), drilled.dot(target.direction)) / kDeg;
      known.inclination_error_deg = d_inc;
      known.version_error_deg = anatomy.has_condyles ? d_ver : std::numeric_limits<double>::quiet_NaN();
      known.entry_u_mm = du;
      known.entry_v_mm = dv;

      // Digitized in a frame of its own, as a digitizer placed anywhere beside the phantom would.
      const geometry::Rigid3 digitizer_from_model = randomPose(rng);
      auto digitize = [&](const Eigen::Vector3d& p) {
        Eigen::Vector3d noise = Eigen::Vector3d::Zero();
        if (o.digitizer_noise_mm > 0) noise = o.digitizer_noise_mm * Eigen::Vector3d(unit(rng), unit(rng), unit(rng));
        return Eigen::Vector3d(digitizer_from_model * p + noise);
      };
      evaluation::TrialRecord r;
      r.points.id = known.trial;
      r.study = o.study;
      r.group = g.name;
      r.operator_name = g.name + "/op" + std::to_string(k % o.operators_per_group + 1);
      r.date = "2026-12-" + std::string(k % 28 + 1 < 10 ? "0" : "") + std::to_string(k % 28 + 1);
      r.plan = o.plan_path;
      r.procedure_s = std::round(std::max(60.0, 300.0 + 60.0 * unit(rng)));
      for (const auto& f : plan.fiducials) r.points.fiducials_mm.emplace_back(f.name, digitize(f.position_mm));
      r.points.entry_mm = digitize(entry);
      r.points.along_mm = digitize(entry + o.along_depth_mm * drilled);
      study.trials.push_back(std::move(r));
      study.truth.push_back(known);
    }
  return study;
}

}  // namespace hipnav::sim
