// The plan being edited: the plan, its femur model and anatomy, the clinical checks of every state, and an undo
// stack whose every step is one whole plan (plans are small). Loading analyses the anatomy, which takes a moment:
// load() is meant to run off the GUI thread and its result is handed over with adopt().
#pragma once

#include <QObject>
#include <QUndoStack>
#include <filesystem>
#include <memory>
#include <optional>

#include "model/mesh.h"
#include "plan/femur_anatomy.h"
#include "plan/plan.h"
#include "plan/plan_proposal.h"

namespace hipnav::ui {

struct LoadedPlanData {
  std::filesystem::path file;
  plan::LoadedPlan loaded;
  plan::FemurAnatomy anatomy;
  std::shared_ptr<const model::SurfaceLocator> surface;
};

// Throws hipnav::Error naming the file and field (plan, model or anatomy).
LoadedPlanData loadPlanData(const std::filesystem::path& file);

// The direction with the given inclination and version (degrees, anatomical frame of the femur), in the sense of
// `like` (towards or away from the head).
Eigen::Vector3d directionFromAngles(const plan::FemurAnatomy& anatomy, double inclination_deg, double version_deg,
                                    const Eigen::Vector3d& like);

// Where the planned axis passes the femoral head's centre: the offset (mm) of the axis line from the centre,
// anterior and superior (the anatomical frame's y and z, each made perpendicular to the direction). A resurfacing
// pin is aimed through the centre or a little superior of it.
Eigen::Vector2d axisOffsetFromHeadCentre(const plan::FemurAnatomy& anatomy, const Eigen::Vector3d& entry_mm,
                                         const Eigen::Vector3d& direction);

class PlanDocument : public QObject {
  Q_OBJECT
 public:
  explicit PlanDocument(QObject* parent = nullptr);
  void adopt(LoadedPlanData data);  // a freshly loaded plan: clears the undo stack
  bool loaded() const { return data_.has_value(); }
  int generation() const { return generation_; }  // counts adopted plans (a view redraws the femur when it changes)

  const plan::Plan& plan() const { return plan_; }
  const model::TriangleMesh& mesh() const { return *data_->loaded.model; }
  const plan::FemurAnatomy& anatomy() const { return data_->anatomy; }
  const plan::PlanReport& report() const { return report_; }
  const std::filesystem::path& file() const { return file_; }
  QUndoStack& undoStack() { return undo_; }

  // Each edit is one undo step (a no-op edit is none). The entry is put on the model's surface.
  void setEntry(const Eigen::Vector3d& point_mm, const QString& what = tr("move the entry"));
  // The direction through the entry towards `point_mm` (a second click), in the plan's sense.
  void aimAt(const Eigen::Vector3d& point_mm);
  void setAngles(double inclination_deg, double version_deg);
  // Moves the entry across the direction (and back onto the surface) until the axis passes the head's centre at
  // this anterior and superior offset (mm); the direction is kept.
  void setAxisOffset(double anterior_mm, double superior_mm);
  void setFiducial(int index, const Eigen::Vector3d& point_mm);
  void addFiducial(const Eigen::Vector3d& point_mm);
  void removeFiducial(int index);
  void setPlan(const plan::Plan& plan, const QString& what);  // any other edit

  // Writes the plan (version 1) and marks the stack clean. Throws hipnav::Error.
  void save(const std::filesystem::path& file);

 signals:
  void changed();

 private:
  friend class PlanEdit;
  void apply(const plan::Plan& plan);  // no undo step: the undo commands call it

  std::optional<LoadedPlanData> data_;
  plan::Plan plan_;
  plan::PlanReport report_;
  std::filesystem::path file_;
  QUndoStack undo_;
  int generation_ = 0;
};

}  // namespace hipnav::ui
