// The simulated post-operative study: the review finds each trial's known errors exactly without digitizer
// noise, close to them with the MicroScribe's noise, and no version without the distal femur; bad options refused.
#include "sim/digitizer_study.h"

#include <gtest/gtest.h>

#include <cmath>

#include "base/error.h"
#include "evaluation/trial_errors.h"
#include "model/mesh.h"
#include "plan/plan_proposal.h"
#include "support/temp_dir.h"

namespace hipnav::sim {
namespace {

using hipnav::testing::sourceDir;

class DigitizerStudyTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const model::TriangleMesh mesh = model::loadMesh(sourceDir() / "resources/models/femur_right_mm.stl");
    anatomy_ = new plan::FemurAnatomy(plan::analyzeFemur(mesh));
    plan_ = new plan::Plan(plan::proposePlan(mesh, *anatomy_, {}));
  }
  static void TearDownTestSuite() {
    delete plan_;
    delete anatomy_;
  }
  static DigitizerStudyOptions options() {
    DigitizerStudyOptions o;
    o.plan_path = "femur.plan.json";
    o.trials_per_group = 10;
    return o;
  }
  static inline plan::FemurAnatomy* anatomy_ = nullptr;
  static inline plan::Plan* plan_ = nullptr;
};

TEST_F(DigitizerStudyTest, WithoutNoiseTheReviewFindsTheKnownErrors) {
  const DigitizerStudy study = simulateDigitizerStudy(*plan_, *anatomy_, options());
  ASSERT_EQ(study.trials.size(), 30u);
  double worst = 0;
  for (size_t i = 0; i < study.trials.size(); ++i) {
    const evaluation::TrialErrors e = evaluation::computeTrialErrors(*plan_, *anatomy_, study.trials[i].points);
    const KnownErrors& k = study.truth[i];
    worst = std::max({worst, std::abs(e.position_error_mm - k.position_error_mm), std::abs(e.direction_error_deg - k.direction_error_deg),
                      std::abs(e.inclination_error_deg - k.inclination_error_deg), std::abs(e.version_error_deg - k.version_error_deg),
                      std::abs(e.entry_offset_mm.x() - k.entry_u_mm), std::abs(e.entry_offset_mm.y() - k.entry_v_mm)});
    EXPECT_LT(e.fre_mm, 1e-9);
  }
  EXPECT_LT(worst, 1e-9);
  EXPECT_EQ(study.trials[0].group, "author");
  EXPECT_EQ(study.trials[29].group, "volunteers");
  EXPECT_EQ(study.trials[4].operator_name, "author/op2");
  EXPECT_EQ(study.trials[0].plan, "femur.plan.json");
}

TEST_F(DigitizerStudyTest, WithDigitizerNoiseTheErrorsStayClose) {
  DigitizerStudyOptions o = options();
  o.digitizer_noise_mm = 0.23;  // the MicroScribe's accuracy
  const DigitizerStudy study = simulateDigitizerStudy(*plan_, *anatomy_, o);
  double sum_fre = 0, worst_mm = 0, worst_deg = 0;
  for (size_t i = 0; i < study.trials.size(); ++i) {
    const evaluation::TrialErrors e = evaluation::computeTrialErrors(*plan_, *anatomy_, study.trials[i].points);
    sum_fre += e.fre_mm;
    worst_mm = std::max(worst_mm, std::abs(e.position_error_mm - study.truth[i].position_error_mm));
    worst_deg = std::max(worst_deg, std::abs(e.direction_error_deg - study.truth[i].direction_error_deg));
  }
  EXPECT_GT(sum_fre / 30, 0.1);  // the noise shows in the registration
  EXPECT_LT(sum_fre / 30, 0.4);
  EXPECT_LT(worst_mm, 1.5);
  EXPECT_LT(worst_deg, 2.0);  // 25 mm between the hole's two points
}

TEST_F(DigitizerStudyTest, WithoutTheDistalFemurThereIsNoVersion) {
  plan::FemurAnatomy proximal = *anatomy_;
  proximal.has_condyles = false;
  const DigitizerStudy study = simulateDigitizerStudy(*plan_, proximal, options());
  for (size_t i = 0; i < study.trials.size(); ++i) {
    EXPECT_TRUE(std::isnan(study.truth[i].version_error_deg));
    const evaluation::TrialErrors e = evaluation::computeTrialErrors(*plan_, proximal, study.trials[i].points);
    EXPECT_TRUE(std::isnan(e.version_error_deg));
    EXPECT_NEAR(e.inclination_error_deg, study.truth[i].inclination_error_deg, 1e-9);
  }
}

TEST_F(DigitizerStudyTest, GroupsAreParsedAndBadOptionsRefused) {
  const DrillingGroup g = parseDrillingGroup("AR:1.2:0.3:1.1:-0.2:1.4");
  EXPECT_EQ(g.name, "AR");
  EXPECT_EQ(g.entry_sd_mm, 1.2);
  EXPECT_EQ(g.version_mean_deg, -0.2);
  for (const char* bad : {"AR", "AR:1:2:3:4", ":1:0:1:0:1", "AR:x:0:1:0:1", "AR:-1:0:1:0:1", "AR:1:0:1:0:1:9", "AR:1:45:1:0:1"})
    EXPECT_THROW(parseDrillingGroup(bad), InvalidInput) << bad;
  DigitizerStudyOptions o = options();
  o.trials_per_group = 0;
  EXPECT_THROW(simulateDigitizerStudy(*plan_, *anatomy_, o), InvalidInput);
  o = options();
  o.plan_path.clear();
  EXPECT_THROW(simulateDigitizerStudy(*plan_, *anatomy_, o), InvalidInput);
  plan::Plan two = *plan_;
  two.fiducials.resize(2);
  EXPECT_THROW(simulateDigitizerStudy(two, *anatomy_, options()), InvalidInput);
}

}  // namespace
}  // namespace hipnav::sim
