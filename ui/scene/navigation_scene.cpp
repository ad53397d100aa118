#include "scene/navigation_scene.h"

#include <vtkActor.h>
#include <vtkCamera.h>
#include <vtkLineSource.h>
#include <vtkPolyData.h>
#include <vtkProperty.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkSphereSource.h>
#include <vtkTextActor.h>
#include <vtkTextProperty.h>

#include "scene/vtk_mesh.h"
#include "streaming/hologram.h"

namespace hipnav::ui {

const char* cameraPresetName(CameraPreset preset) {
  switch (preset) {
    case CameraPreset::anterior: return "anterior";
    case CameraPreset::lateral: return "lateral";
    case CameraPreset::along_plan: return "along the plan";
  }
  return "?";
}

struct NavigationScene::Actors {
  vtkSmartPointer<vtkRenderer> renderer = vtkSmartPointer<vtkRenderer>::New();
  vtkSmartPointer<vtkRenderer> overlay = vtkSmartPointer<vtkRenderer>::New();  // layer 1, same camera
  vtkSmartPointer<vtkActor> femur, head, shaft, drill, ir, depth, obstacles, fiducials, selected, head_sphere, neck_axis, shaft_axis;
  vtkSmartPointer<vtkTextActor> caption = vtkSmartPointer<vtkTextActor>::New();
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double size_mm = 200;
  std::optional<plan::FemurAnatomy> anatomy;
  Eigen::Vector3d entry = Eigen::Vector3d::Zero(), direction = Eigen::Vector3d::UnitZ();
  bool has_plan = false;

  void replace(vtkSmartPointer<vtkActor>& slot, vtkSmartPointer<vtkActor> actor, bool on_top = false) {
    if (slot) {
      renderer->RemoveActor(slot);
      overlay->RemoveActor(slot);
    }
    slot = std::move(actor);
    if (slot) (on_top ? overlay : renderer)->AddActor(slot);
  }
  void points(vtkSmartPointer<vtkActor>& slot, const std::vector<Eigen::Vector3d>& pts, const std::array<double, 3>& rgb, float size,
              bool on_top = false) {
    replace(slot, pts.empty() ? nullptr : makeActor(pointsPolyData(pts), rgb), on_top);
    if (slot) {
      slot->GetProperty()->SetPointSize(size);
      slot->GetProperty()->SetRenderPointsAsSpheres(true);
      slot->GetProperty()->LightingOff();
    }
  }
};

namespace {

vtkSmartPointer<vtkActor> lineActor(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const std::array<double, 3>& rgb) {
  vtkNew<vtkLineSource> line;
  line->SetPoint1(a.data());
  line->SetPoint2(b.data());
  line->Update();
  auto actor = makeActor(line->GetOutput(), rgb);
  actor->GetProperty()->SetLineWidth(2.5);
  actor->GetProperty()->LightingOff();
  return actor;
}

}  // namespace

NavigationScene::NavigationScene() : a_(std::make_unique<Actors>()) {
  a_->renderer->SetBackground(0.08, 0.09, 0.12);
  a_->renderer->SetBackground2(0.20, 0.22, 0.27);
  a_->renderer->GradientBackgroundOn();
  a_->caption->GetTextProperty()->SetFontSize(15);
  a_->caption->GetTextProperty()->SetColor(0.9, 0.9, 0.9);
  a_->caption->SetDisplayPosition(10, 10);
  a_->renderer->AddViewProp(a_->caption);
  a_->drill = makeActor(drillShape(), {0.7, 0.75, 0.85});
  a_->drill->VisibilityOff();
  a_->renderer->AddActor(a_->drill);
  a_->overlay->SetLayer(1);
  a_->overlay->InteractiveOff();
  a_->overlay->SetActiveCamera(a_->renderer->GetActiveCamera());
}

void NavigationScene::attach(vtkRenderWindow* window) const {
  window->SetNumberOfLayers(2);
  window->AddRenderer(a_->renderer);
  window->AddRenderer(a_->overlay);
}

NavigationScene::~NavigationScene() = default;

vtkRenderer* NavigationScene::renderer() const { return a_->renderer; }

void NavigationScene::setFemur(const model::TriangleMesh& mesh) {
  a_->replace(a_->femur, makeActor(toPolyData(mesh), kBoneColour));
  a_->femur->GetProperty()->SetSpecular(0.15);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  if (!mesh.vertices.empty()) {
    a_->centre = 0.5 * (lo + hi);
    a_->size_mm = (hi - lo).norm();
  }
}

void NavigationScene::setAnatomy(const std::optional<plan::FemurAnatomy>& anatomy, bool draw) {
  a_->anatomy = anatomy;
  if (!anatomy || !draw) {
    a_->replace(a_->head_sphere, nullptr);
    a_->replace(a_->neck_axis, nullptr);
    a_->replace(a_->shaft_axis, nullptr);
    return;
  }
  vtkNew<vtkSphereSource> sphere;
  sphere->SetCenter(anatomy->head.centre_mm.data());
  sphere->SetRadius(anatomy->head.radius_mm);
  sphere->SetThetaResolution(24);
  sphere->SetPhiResolution(12);
  sphere->Update();
  a_->replace(a_->head_sphere, makeActor(sphere->GetOutput(), {0.35, 0.7, 1.0}));
  a_->head_sphere->GetProperty()->SetRepresentationToWireframe();
  a_->head_sphere->GetProperty()->SetOpacity(0.3);
  a_->head_sphere->GetProperty()->LightingOff();
  const plan::AxisLine& n = anatomy->neck;
  a_->replace(a_->neck_axis, lineActor(n.point_mm - 60 * n.direction, n.point_mm + 40 * n.direction, {0.35, 0.7, 1.0}), true);
  const plan::AxisLine& s = anatomy->shaft;
  a_->replace(a_->shaft_axis, lineActor(s.point_mm - 0.5 * anatomy->length_mm * s.direction,
                                        s.point_mm + 0.3 * anatomy->length_mm * s.direction, {1.0, 0.75, 0.3}), true);
}

void NavigationScene::setPlannedHole(const Eigen::Vector3d& entry_mm, const Eigen::Vector3d& direction) {
  a_->entry = entry_mm;
  a_->direction = direction.normalized();
  a_->has_plan = true;
  const model::TriangleMesh arrow = streaming::makeArrowMesh();
  const ArrowParts parts = splitArrow(arrow);
  const geometry::Rigid3 femur_from_arrow = streaming::femurFromArrow(entry_mm, a_->direction);
  guidance::Indicator head = guidance::Indicator::not_tracked, shaft = guidance::Indicator::not_tracked;
  a_->replace(a_->head, makeActor(toPolyData(arrow, parts.head), indicatorColour(head)));
  a_->replace(a_->shaft, makeActor(toPolyData(arrow, parts.shaft), indicatorColour(shaft)));
  place(a_->head, femur_from_arrow);
  place(a_->shaft, femur_from_arrow);
  for (vtkActor* actor : {a_->head.Get(), a_->shaft.Get()}) actor->GetProperty()->SetAmbient(0.35);
}

void NavigationScene::setGuidance(guidance::Indicator head, guidance::Indicator shaft) {
  if (!a_->head) return;
  const auto h = indicatorColour(head), s = indicatorColour(shaft);
  a_->head->GetProperty()->SetColor(h[0], h[1], h[2]);
  a_->shaft->GetProperty()->SetColor(s[0], s[1], s[2]);
}

void NavigationScene::setDrill(const std::optional<geometry::Rigid3>& femur_from_drill) { place(a_->drill, femur_from_drill); }

void NavigationScene::setIrSpheres(const std::vector<Eigen::Vector3d>& centres_mm, double radius_mm) {
  a_->points(a_->ir, centres_mm, {0.85, 0.85, 0.95}, static_cast<float>(std::max(4.0, radius_mm)));
}

void NavigationScene::setDepthPoints(const std::vector<Eigen::Vector3d>& points_mm) {
  a_->points(a_->depth, points_mm, {0.3, 0.75, 0.95}, 2.0f);
  depth_points_ = points_mm.size();
}

void NavigationScene::setObstaclePoints(const std::vector<Eigen::Vector3d>& points_mm) {
  a_->points(a_->obstacles, points_mm, {1.0, 0.55, 0.0}, 3.0f);
  obstacle_points_ = points_mm.size();
}

void NavigationScene::setFiducials(const std::vector<Eigen::Vector3d>& points_mm, int selected) {
  a_->points(a_->fiducials, points_mm, {0.95, 0.85, 0.1}, 9.0f, true);
  std::vector<Eigen::Vector3d> chosen;
  if (selected >= 0 && selected < static_cast<int>(points_mm.size())) chosen.push_back(points_mm[static_cast<std::size_t>(selected)]);
  a_->points(a_->selected, chosen, {1.0, 0.3, 0.9}, 14.0f, true);
}

void NavigationScene::setCaption(const std::string& text) { a_->caption->SetInput(text.c_str()); }

void NavigationScene::applyCamera(CameraPreset preset) {
  Eigen::Vector3d focus = a_->anatomy ? a_->anatomy->head.centre_mm : a_->centre;
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ(), towards_camera = -Eigen::Vector3d::UnitY();
  double distance = 0.9 * a_->size_mm;
  if (a_->anatomy) {
    const Eigen::Matrix3d r = a_->anatomy->femur_from_anatomical.rotation().toRotationMatrix();
    up = r.col(2);  // proximal
    // Anterior: from +y; lateral: from the lateral side (minus medial).
    towards_camera = preset == CameraPreset::lateral ? Eigen::Vector3d(-a_->anatomy->medial()) : Eigen::Vector3d(r.col(1));
    distance = 250;
  }
  if (preset == CameraPreset::along_plan && a_->has_plan) {
    focus = a_->entry;
    towards_camera = -a_->direction;
    up = std::abs(a_->direction.dot(up)) > 0.95 ? Eigen::Vector3d(Eigen::Vector3d::UnitY()) : up;
    distance = 220;
  }
  vtkCamera* camera = a_->renderer->GetActiveCamera();
  const Eigen::Vector3d position = focus + distance * towards_camera.normalized();
  camera->SetFocalPoint(focus.data());
  camera->SetPosition(position.data());
  camera->SetViewUp(up.data());
  camera->SetViewAngle(30);
  a_->renderer->ResetCameraClippingRange();
  a_->overlay->ResetCameraClippingRange();
}

}  // namespace hipnav::ui
