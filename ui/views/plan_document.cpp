#include "views/plan_document.h"

#include <QUndoCommand>
#include <cmath>

#include "base/error.h"

namespace hipnav::ui {

class PlanEdit : public QUndoCommand {
 public:
  PlanEdit(PlanDocument& doc, plan::Plan before, plan::Plan after, const QString& text)
      : QUndoCommand(text), doc_(doc), before_(std::move(before)), after_(std::move(after)) {}
  void undo() override { doc_.apply(before_); }
  void redo() override { doc_.apply(after_); }

 private:
  PlanDocument& doc_;
  plan::Plan before_, after_;
};

namespace {
bool samePlan(const plan::Plan& a, const plan::Plan& b) {
  if (!a.entry_mm.isApprox(b.entry_mm, 0) || !a.direction.isApprox(b.direction, 0) || a.fiducials.size() != b.fiducials.size())
    return false;
  for (std::size_t i = 0; i < a.fiducials.size(); ++i)
    if (a.fiducials[i].name != b.fiducials[i].name || a.fiducials[i].position_mm != b.fiducials[i].position_mm) return false;
  return a.position_threshold_mm == b.position_threshold_mm && a.angle_threshold_deg == b.angle_threshold_deg && a.name == b.name;
}
}  // namespace

LoadedPlanData loadPlanData(const std::filesystem::path& file) {
  LoadedPlanData d;
  d.file = file;
  d.loaded = plan::loadPlan(file);
  plan::AnatomyOptions options;
  options.side = d.loaded.plan.side;
  d.anatomy = plan::analyzeFemur(*d.loaded.model, options);
  d.surface = std::make_shared<model::SurfaceLocator>(*d.loaded.model);
  return d;
}

Eigen::Vector3d directionFromAngles(const plan::FemurAnatomy& anatomy, double inclination_deg, double version_deg,
                                    const Eigen::Vector3d& like) {
  constexpr double kPi = 3.14159265358979323846;
  const double theta = inclination_deg * kPi / 180, psi = version_deg * kPi / 180;
  const Eigen::Matrix3d r = anatomy.femur_from_anatomical.rotation().toRotationMatrix();
  const double medial_x = (r.transpose() * anatomy.medial()).x() >= 0 ? 1.0 : -1.0;
  // Towards the head: coronal projection at theta from +z (towards medial), transverse at psi from medial.
  const double a = std::sin(theta);
  const Eigen::Vector3d h_anatomical(medial_x * a, a * std::tan(psi), std::cos(theta));
  Eigen::Vector3d h = (r * h_anatomical).normalized();
  if (like.dot(anatomy.towardsHead(like)) < 0) h = -h;
  return h;
}

PlanDocument::PlanDocument(QObject* parent) : QObject(parent) {}

void PlanDocument::adopt(LoadedPlanData data) {
  file_ = data.file;
  plan_ = data.loaded.plan;
  data_ = std::move(data);
  ++generation_;
  undo_.clear();
  apply(plan_);
}

void PlanDocument::apply(const plan::Plan& p) {
  plan_ = p;
  report_ = plan::checkPlan(*data_->loaded.model, data_->anatomy, plan_);
  emit changed();
}

void PlanDocument::setPlan(const plan::Plan& p, const QString& what) {
  if (!data_ || samePlan(p, plan_)) return;
  undo_.push(new PlanEdit(*this, plan_, p, what));
}

void PlanDocument::setEntry(const Eigen::Vector3d& point_mm, const QString& what) {
  if (!data_) return;
  plan::Plan p = plan_;
  p.entry_mm = data_->surface->closest(point_mm).point;
  setPlan(p, what);
}

void PlanDocument::aimAt(const Eigen::Vector3d& point_mm) {
  if (!data_) return;
  Eigen::Vector3d d = point_mm - plan_.entry_mm;
  if (d.norm() < 1.0) return;  // too close to tell a direction
  d.normalize();
  if (d.dot(plan_.direction) < 0) d = -d;
  plan::Plan p = plan_;
  p.direction = d;
  setPlan(p, tr("aim the hole"));
}

void PlanDocument::setAngles(double inclination_deg, double version_deg) {
  if (!data_) return;
  plan::Plan p = plan_;
  p.direction = directionFromAngles(data_->anatomy, inclination_deg, version_deg, plan_.direction);
  setPlan(p, tr("set inclination and version"));
}

namespace {

// The anterior and superior axes of the offset, perpendicular to the direction.
std::pair<Eigen::Vector3d, Eigen::Vector3d> offsetAxes(const plan::FemurAnatomy& anatomy, const Eigen::Vector3d& direction) {
  const Eigen::Vector3d d = direction.normalized();
  const Eigen::Matrix3d r = anatomy.femur_from_anatomical.rotation().toRotationMatrix();
  Eigen::Vector3d anterior = r.col(1) - r.col(1).dot(d) * d;
  if (anterior.norm() < 1e-6) anterior = r.col(0) - r.col(0).dot(d) * d;
  anterior.normalize();
  return {anterior, d.cross(anterior).dot(r.col(2)) >= 0 ? d.cross(anterior) : Eigen::Vector3d(-d.cross(anterior))};
}

}  // namespace

Eigen::Vector2d axisOffsetFromHeadCentre(const plan::FemurAnatomy& anatomy, const Eigen::Vector3d& entry_mm,
                                         const Eigen::Vector3d& direction) {
  const auto [anterior, superior] = offsetAxes(anatomy, direction);
  const Eigen::Vector3d from_centre = entry_mm - anatomy.head.centre_mm;
  return {from_centre.dot(anterior), from_centre.dot(superior)};
}

void PlanDocument::setAxisOffset(double anterior_mm, double superior_mm) {
  if (!data_) return;
  plan::Plan p = plan_;
  const auto axes = offsetAxes(data_->anatomy, p.direction);
  // Across the direction, then back onto the surface (which moves it a little along the normal): a few rounds.
  for (int round = 0; round < 4; ++round) {
    const Eigen::Vector2d now = axisOffsetFromHeadCentre(data_->anatomy, p.entry_mm, p.direction);
    const Eigen::Vector3d step = (anterior_mm - now.x()) * axes.first + (superior_mm - now.y()) * axes.second;
    if (step.norm() < 0.01) break;
    p.entry_mm = data_->surface->closest(p.entry_mm + step).point;
  }
  setPlan(p, tr("set the axis offset"));
}

void PlanDocument::setFiducial(int index, const Eigen::Vector3d& point_mm) {
  if (!data_ || index < 0 || index >= static_cast<int>(plan_.fiducials.size())) return;
  plan::Plan p = plan_;
  p.fiducials[static_cast<std::size_t>(index)].position_mm = data_->surface->closest(point_mm).point;
  setPlan(p, tr("move fiducial %1").arg(QString::fromStdString(p.fiducials[static_cast<std::size_t>(index)].name)));
}

void PlanDocument::addFiducial(const Eigen::Vector3d& point_mm) {
  if (!data_ || plan_.fiducials.size() >= plan::kMaxFiducials) return;
  plan::Plan p = plan_;
  // The first free name F01, F02, ...
  for (int n = 1;; ++n) {
    char name[16];
    std::snprintf(name, sizeof name, "F%02d", n);
    bool used = false;
    for (const plan::Fiducial& f : p.fiducials) used = used || f.name == name;
    if (!used) {
      p.fiducials.push_back({name, data_->surface->closest(point_mm).point});
      break;
    }
  }
  setPlan(p, tr("add fiducial %1").arg(QString::fromStdString(p.fiducials.back().name)));
}

void PlanDocument::removeFiducial(int index) {
  if (!data_ || index < 0 || index >= static_cast<int>(plan_.fiducials.size())) return;
  plan::Plan p = plan_;
  const std::string name = p.fiducials[static_cast<std::size_t>(index)].name;
  p.fiducials.erase(p.fiducials.begin() + index);
  setPlan(p, tr("remove fiducial %1").arg(QString::fromStdString(name)));
}

void PlanDocument::save(const std::filesystem::path& file) {
  plan::savePlan(plan_, file);
  file_ = file;
  undo_.setClean();
}

}  // namespace hipnav::ui
