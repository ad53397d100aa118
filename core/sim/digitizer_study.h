// A simulated post-operative study: for every trial a guide hole drilled off the plan by known errors, and the
// phantom's fiducials and the hole digitized (as with the seed's MicroScribe) in a digitizer frame of its own,
// with optional digitizer noise. With no noise the review must find the known errors exactly.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "evaluation/measurements.h"
#include "plan/femur_anatomy.h"
#include "plan/plan.h"

namespace hipnav::sim {

// How one group drills: the entry off the plan on the bullseye axes (normal, SD per axis) and the direction off in
// inclination and version (normal, mean and SD; + is varus / anteversion, as in the review).
struct DrillingGroup {
  std::string name;
  double entry_sd_mm = 1.0;
  double inclination_mean_deg = 0, inclination_sd_deg = 1.0;
  double version_mean_deg = 0, version_sd_deg = 1.0;
};
// "NAME:ENTRY_SD_MM:INC_MEAN:INC_SD:VER_MEAN:VER_SD", e.g. "AR:1.2:0.3:1.1:-0.2:1.4". Throws InvalidInput.
DrillingGroup parseDrillingGroup(const std::string& text);
// Three groups modelled on the seed's study (the AR navigation by its author, the same with an obstacle, volunteers).
std::vector<DrillingGroup> defaultDrillingGroups();

struct DigitizerStudyOptions {
  std::string study = "SIM";
  std::string plan_path;              // written into every trial
  std::vector<DrillingGroup> groups = defaultDrillingGroups();
  int trials_per_group = 30;
  int operators_per_group = 3;        // op1..opN take turns
  double digitizer_noise_mm = 0;      // SD per axis of every digitized point
  double along_depth_mm = 25;         // the second point, this far down the hole
  std::uint64_t seed = 1;
  void validate() const;              // throws InvalidInput
};

// What the review should find for a trial (exact without digitizer noise).
struct KnownErrors {
  std::string trial;
  double position_error_mm = 0, direction_error_deg = 0, inclination_error_deg = 0, version_error_deg = 0;
  double entry_u_mm = 0, entry_v_mm = 0;
};

struct DigitizerStudy {
  std::vector<evaluation::TrialRecord> trials;
  std::vector<KnownErrors> truth;
};

// Throws InvalidInput for bad options, or a plan with fewer than 3 fiducials. Version errors need the distal femur
// (anatomy.has_condyles); without it the direction is varied in inclination only and the known version is NaN.
DigitizerStudy simulateDigitizerStudy(const plan::Plan& plan, const plan::FemurAnatomy& anatomy,
                                      const DigitizerStudyOptions& options);

}  // namespace hipnav::sim
