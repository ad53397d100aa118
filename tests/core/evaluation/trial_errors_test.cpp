// Per-trial errors on a phantom with known errors: the digitized fiducials and hole are the plan's, moved by a
// known hole error and then by an arbitrary digitizer placement; the errors come back to 1e-6 mm / 1e-6 deg.
#include "evaluation/trial_errors.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "base/error.h"
#include "guidance/guidance.h"
#include "model/mesh.h"
#include "plan/plan_proposal.h"
#include "support/temp_dir.h"

namespace hipnav::evaluation {
namespace {

using geometry::Rigid3;
using hipnav::testing::sourceDir;
constexpr double kDeg = 3.14159265358979323846 / 180;

class TrialErrorsTest : public ::testing::Test {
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
  // The head-ward direction with inclination alpha and version beta in the anatomical frame (the definitions of
  // femur_anatomy.h, written out independently): h = (medial, tan beta, cot alpha), medial = -x for a right femur.
  static Eigen::Vector3d headward(double inclination_deg, double version_deg) {
    const Eigen::Vector3d h(-1, std::tan(version_deg * kDeg), 1 / std::tan(inclination_deg * kDeg));
    return anatomy_->femur_from_anatomical.rotate(h.normalized());
  }
  static DigitizedTrial digitize(const Eigen::Vector3d& entry_model, const Eigen::Vector3d& direction_model,
                                 const Rigid3& digitizer_from_model) {
    DigitizedTrial t;
    t.id = "T1";
    for (const auto& f : plan_->fiducials) t.fiducials_mm.emplace_back(f.name, digitizer_from_model * f.position_mm);
    t.entry_mm = digitizer_from_model * entry_model;
    t.along_mm = digitizer_from_model * (entry_model + 30 * direction_model);
    return t;
  }
  static plan::FemurAnatomy* anatomy_;
  static plan::Plan* plan_;
};
plan::FemurAnatomy* TrialErrorsTest::anatomy_ = nullptr;
plan::Plan* TrialErrorsTest::plan_ = nullptr;

TEST_F(TrialErrorsTest, KnownErrorsComeBackExactly) {
  plan::Plan p = *plan_;
  p.direction = headward(45, 12);  // a valgus plan, drilled towards the head (lateral approach)
  const Rigid3 digitizer_from_model = Rigid3::translation({412, -87, 230}) * Rigid3::fromAxisAngle({0.4, -1.1, 2.0});
  const guidance::GuidanceTarget target = guidance::targetFromPlan(p);
  // The hole: 1.2 mm along u and -0.9 mm along v off the entry, 2 deg more varus and 3 deg less anteverted.
  const Eigen::Vector3d entry = p.entry_mm + 1.2 * target.u - 0.9 * target.v;
  const Eigen::Vector3d direction = headward(47, 9);
  const TrialErrors e = computeTrialErrors(p, *anatomy_, digitize(entry, direction, digitizer_from_model));
  EXPECT_NEAR(e.position_error_mm, std::hypot(1.2, 0.9), 1e-6);
  EXPECT_NEAR(e.entry_offset_mm.x(), 1.2, 1e-6);
  EXPECT_NEAR(e.entry_offset_mm.y(), -0.9, 1e-6);
  EXPECT_NEAR(e.inclination_error_deg, 2.0, 1e-6);
  EXPECT_NEAR(e.version_error_deg, -3.0, 1e-6);
  EXPECT_NEAR(e.direction_error_deg, std::acos(std::clamp(direction.dot(p.direction), -1.0, 1.0)) / kDeg, 1e-6);
  EXPECT_LT(e.fre_mm, 1e-9);
  EXPECT_TRUE(e.model_from_digitizer.isApprox(digitizer_from_model.inverse(), 1e-9, 1e-9));
  EXPECT_FALSE(e.within_guidance);  // the angle is over 2.5 deg
  EXPECT_TRUE(e.acceptable);        // but within 4 mm / 4 deg
  for (const auto& r : e.residuals) EXPECT_FALSE(r.outlier) << r.name;
}

TEST_F(TrialErrorsTest, AMisdigitizedFiducialIsFlagged) {
  DigitizedTrial t = digitize(plan_->entry_mm, plan_->direction, Rigid3::translation({10, 20, 30}));
  t.fiducials_mm[3].second += Eigen::Vector3d(4, -3, 2);
  const TrialErrors e = computeTrialErrors(*plan_, *anatomy_, t);
  for (size_t i = 0; i < e.residuals.size(); ++i) EXPECT_EQ(e.residuals[i].outlier, i == 3) << e.residuals[i].name;
  EXPECT_GT(e.fre_mm, 1);
}

TEST_F(TrialErrorsTest, BadTrialsAreRefusedNamingTheTrialAndTheReason) {
  const DigitizedTrial good = digitize(plan_->entry_mm, plan_->direction, Rigid3());
  struct Case {
    DigitizedTrial trial;
    const char* reason;
  };
  std::vector<Case> cases;
  DigitizedTrial t = good;
  t.fiducials_mm.resize(2);
  cases.push_back({t, "at least 3"});
  t = good;
  t.fiducials_mm[1].first = "F99";
  cases.push_back({t, "no fiducial F99"});
  t = good;
  t.fiducials_mm[2].first = t.fiducials_mm[1].first;
  cases.push_back({t, "given twice"});
  t = good;
  t.fiducials_mm.resize(3);
  t.fiducials_mm[1].second = t.fiducials_mm[0].second + Eigen::Vector3d(10, 0, 0);
  t.fiducials_mm[2].second = t.fiducials_mm[0].second + Eigen::Vector3d(20, 0, 0);
  cases.push_back({t, "collinear"});
  t = good;
  t.along_mm = t.entry_mm;
  cases.push_back({t, "1 mm apart"});
  for (const Case& c : cases) {
    try {
      computeTrialErrors(*plan_, *anatomy_, c.trial);
      ADD_FAILURE() << c.reason;
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find("trial 'T1'"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(c.reason), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace hipnav::evaluation
