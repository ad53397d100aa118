// Planning as a person does it: open the demo plan, click the femur to move the entry, undo and redo, set the
// angles, edit fiducials, save, and reload the same plan. Bad files are messages that name them.
#include <gtest/gtest.h>

#include <QDoubleSpinBox>
#include <QTest>
#include <QVTKOpenGLNativeWidget.h>
#include <vtkGenericOpenGLRenderWindow.h>

#include "base/error.h"
#include "main_window.h"
#include "support/temp_dir.h"
#include "ui_fixtures.h"
#include "views/planning_view.h"

namespace hipnav::ui {
namespace {

void expectSamePlan(const plan::Plan& a, const plan::Plan& b, double tol = 1e-9) {
  EXPECT_LE((a.entry_mm - b.entry_mm).norm(), tol);
  EXPECT_LE((a.direction - b.direction).norm(), tol);
  ASSERT_EQ(a.fiducials.size(), b.fiducials.size());
  for (std::size_t i = 0; i < a.fiducials.size(); ++i) {
    EXPECT_EQ(a.fiducials[i].name, b.fiducials[i].name);
    EXPECT_LE((a.fiducials[i].position_mm - b.fiducials[i].position_mm).norm(), tol);
  }
}

struct PlanningFixture : ::testing::Test {
  PlanDocument doc;
  std::unique_ptr<PlanningView> view;
  void SetUp() override {
    doc.adopt(demoPlanData());
    view = std::make_unique<PlanningView>(doc);
    view->resize(1000, 700);
    view->show();
    ASSERT_TRUE(QTest::qWaitForWindowExposed(view.get()));
    view->view()->renderWindow()->Render();
  }
};

TEST_F(PlanningFixture, AClickMovesTheEntryOntoTheSurfaceUndoRestoresItAndTheSavedPlanReloadsEqual) {
  const plan::Plan original = doc.plan();
  view->setClickMode(PlanningView::ClickMode::entry);
  // The view looks at the femoral head from the anterior: its centre is on the head, far from the lateral entry.
  QTest::mouseClick(view->view(), Qt::LeftButton, Qt::NoModifier, view->view()->rect().center());
  const plan::Plan moved = doc.plan();
  EXPECT_GT((moved.entry_mm - original.entry_mm).norm(), 20.0);
  EXPECT_LT((moved.entry_mm - demoPlanData().anatomy.head.centre_mm).norm(), demoPlanData().anatomy.head.radius_mm + 2.0);
  EXPECT_LT(demoPlanData().surface->closest(moved.entry_mm).distance_mm, 1e-6);
  EXPECT_EQ(doc.undoStack().count(), 1);
  EXPECT_NE(view->readouts(), "");

  doc.undoStack().undo();
  expectSamePlan(doc.plan(), original, 0);
  doc.undoStack().redo();
  expectSamePlan(doc.plan(), moved, 0);

  hipnav::testing::TempDir dir;
  const std::filesystem::path file = dir / "edited.plan.json";
  doc.save(file);
  EXPECT_TRUE(doc.undoStack().isClean());
  const plan::LoadedPlan reloaded = plan::loadPlan(file);
  expectSamePlan(reloaded.plan, moved);
  EXPECT_EQ(reloaded.plan.model_path, original.model_path);
}

TEST_F(PlanningFixture, InclinationAndVersionSetTheDirectionTheChecksThenReport) {
  const plan::PlanReport before = doc.report();
  ASSERT_TRUE(before.version_available);
  doc.setAngles(before.inclination_deg + 5.0, before.version_deg - 3.0);
  EXPECT_NEAR(doc.report().inclination_deg, before.inclination_deg + 5.0, 1e-6);
  EXPECT_NEAR(doc.report().version_deg, before.version_deg - 3.0, 1e-6);
  EXPECT_GT(doc.plan().direction.dot(demoPlanData().loaded.plan.direction), 0.98) << "the sense of the hole is kept";
  EXPECT_NEAR(doc.report().stem_shaft_angle_deg, 180.0 - doc.report().inclination_deg, 1e-9);
  doc.undoStack().undo();
  EXPECT_NEAR(doc.report().inclination_deg, before.inclination_deg, 1e-9);
}

// The offset spin boxes move the entry across the hole (and onto the surface) until the axis passes the head's
// centre where they say; the direction stays; undo puts the entry back.
TEST_F(PlanningFixture, TheOffsetSpinBoxesMoveTheAxisPastTheHeadCentre) {
  const plan::Plan original = doc.plan();
  const plan::FemurAnatomy& anatomy = demoPlanData().anatomy;
  const Eigen::Vector2d before = axisOffsetFromHeadCentre(anatomy, original.entry_mm, original.direction);
  auto boxes = view->findChildren<QDoubleSpinBox*>();
  QDoubleSpinBox* superior = nullptr;
  for (QDoubleSpinBox* b : boxes)
    if (b->toolTip().contains("superior")) superior = b;
  ASSERT_NE(superior, nullptr);
  EXPECT_NEAR(superior->value(), before.y(), 0.05) << "the box shows the plan's offset";
  superior->setValue(before.y() + 3.0);
  const Eigen::Vector2d after = axisOffsetFromHeadCentre(anatomy, doc.plan().entry_mm, doc.plan().direction);
  EXPECT_NEAR(after.y(), before.y() + 3.0, 0.2);
  EXPECT_NEAR(after.x(), before.x(), 0.2);
  EXPECT_LT((doc.plan().direction - original.direction).norm(), 1e-12);
  EXPECT_LT(doc.report().entry_distance_to_surface_mm, 0.01);
  doc.undoStack().undo();
  EXPECT_LT((doc.plan().entry_mm - original.entry_mm).norm(), 1e-12);
}

TEST_F(PlanningFixture, AimingTurnsTheHoleThroughTheEntry) {
  const plan::Plan original = doc.plan();
  const Eigen::Vector3d target = demoPlanData().anatomy.head.centre_mm;
  doc.aimAt(target);
  EXPECT_LT((doc.plan().entry_mm - original.entry_mm).norm(), 1e-12);
  EXPECT_LT((doc.plan().direction - (target - original.entry_mm).normalized()).norm(), 1e-12);
}

TEST_F(PlanningFixture, FiducialsAreAddedMovedAndRemovedWithUndo) {
  const std::size_t n = doc.plan().fiducials.size();
  doc.addFiducial(demoPlanData().anatomy.head.centre_mm + Eigen::Vector3d(0, 0, 100));
  ASSERT_EQ(doc.plan().fiducials.size(), n + 1);
  EXPECT_LT(demoPlanData().surface->closest(doc.plan().fiducials.back().position_mm).distance_mm, 1e-6);
  EXPECT_EQ(doc.plan().fiducials.back().name.substr(0, 1), "F");
  doc.setFiducial(0, doc.plan().fiducials[0].position_mm + Eigen::Vector3d(5, 0, 0));
  doc.removeFiducial(1);
  EXPECT_EQ(doc.plan().fiducials.size(), n);
  EXPECT_EQ(doc.undoStack().count(), 3);
  while (doc.undoStack().canUndo()) doc.undoStack().undo();
  expectSamePlan(doc.plan(), demoPlanData().loaded.plan, 0);
}

TEST(PlanFiles, ABadPlanIsAMessageThatNamesTheFileAndTheWindowStaysUp) {
  hipnav::testing::TempDir dir;
  const std::filesystem::path bad = dir / "bad.plan.json";
  hipnav::testing::writeFile(bad, R"({"version": 1, "name": "x", "model": "missing.stl"})");
  EXPECT_THROW(loadPlanData(bad), Error);
  MainWindow window(setup::SessionRequest{});
  window.openPlan(QString::fromStdString(bad.string()));
  ASSERT_EVENTUALLY(!window.loading() && !window.lastError().isEmpty(), 30000);
  EXPECT_NE(window.lastError().toStdString().find("bad.plan.json"), std::string::npos) << window.lastError().toStdString();
  EXPECT_FALSE(window.document().loaded());
}

TEST(PlanFiles, OpeningAPlanCanBeCancelledAndTheWindowKeepsWhatItHad) {
  MainWindow window(setup::SessionRequest{});
  window.openPlan(QString::fromStdString(demoPlanFile().string()));
  ASSERT_TRUE(window.loading());
  window.cancelLoading();
  ASSERT_EVENTUALLY(!window.loading(), 60000);
  QTest::qWait(50);
  EXPECT_FALSE(window.document().loaded());
  EXPECT_TRUE(window.lastError().isEmpty()) << window.lastError().toStdString();
}

}  // namespace
}  // namespace hipnav::ui
