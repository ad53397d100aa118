// Shared by the registration tests: the demo femur prepared as `register` prepares it, and depth frames of the
// simulated operating room with their true cam_from_femur.
#pragma once

#include <memory>

#include "plan/femur_anatomy.h"
#include "plan/plan.h"
#include "registration/femur_model.h"
#include "sim/operating_room.h"
#include "sim/scenario.h"
#include "support/temp_dir.h"

namespace hipnav::registration::testing {

inline constexpr double kRoiRadiusMm = 70;

struct DemoFemur {
  plan::LoadedPlan plan;
  plan::FemurAnatomy anatomy;
  std::shared_ptr<const FemurModel> model;
};

inline const DemoFemur& demoFemur() {
  static const DemoFemur* femur = [] {
    auto* f = new DemoFemur{plan::loadPlan(hipnav::testing::sourceDir() / "plans/demo.plan.json"), {}, nullptr};
    plan::AnatomyOptions options;
    options.side = f->plan.plan.side;
    f->anatomy = plan::analyzeFemur(*f->plan.model, options);
    FemurModelOptions model_options;
    model_options.region = {f->anatomy.head.centre_mm, kRoiRadiusMm + 30};
    f->model = FemurModel::prepare(*f->plan.model, model_options);
    return f;
  }();
  return *femur;
}

// The depth camera's scenario: only the depth camera renders.
inline sim::Scenario depthScenario() {
  sim::Scenario s = sim::loadScenario(hipnav::testing::sourceDir() / "resources/scenarios/register-depth.json",
                                      hipnav::testing::sourceDir() / "resources").scenario;
  return s;
}

inline geometry::Rigid3 camFromFemur(const sim::Truth& t) { return t.world_from_cam.inverse() * t.world_from_femur; }

}  // namespace hipnav::registration::testing
