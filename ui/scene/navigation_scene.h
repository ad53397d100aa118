// The hologram-equivalent 3-D scene, drawn in the femur (model and plan) frame: the femur, the planned hole as the
// headset's arrow (head and shaft coloured by the guidance state), the drill, the IR targets' spheres, the depth
// camera's points and the obstacles, and for planning the head sphere, neck and shaft axes and the fiducials.
// Owns a vtkRenderer; a window (the Qt widget, or an offscreen one in tests) shows it.
#pragma once

#include <vtkSmartPointer.h>

#include <optional>
#include <string>
#include <vector>

#include "geometry/rigid3.h"
#include "guidance/guidance.h"
#include "model/mesh.h"
#include "plan/femur_anatomy.h"

class vtkActor;
class vtkRenderer;
class vtkRenderWindow;
class vtkTextActor;

namespace hipnav::ui {

enum class CameraPreset { anterior, lateral, along_plan };
const char* cameraPresetName(CameraPreset preset);

class NavigationScene {
 public:
  NavigationScene();
  ~NavigationScene();
  NavigationScene(const NavigationScene&) = delete;
  NavigationScene& operator=(const NavigationScene&) = delete;

  vtkRenderer* renderer() const;
  // Adds the scene's renderers to a window: the scene, and over it a layer that draws the anatomy's axes and the
  // fiducials through the bone.
  void attach(vtkRenderWindow* window) const;

  void setFemur(const model::TriangleMesh& mesh);
  // The anatomy aims the camera presets; `draw` also shows the head sphere, neck and shaft axes (planning).
  void setAnatomy(const std::optional<plan::FemurAnatomy>& anatomy, bool draw = true);
  void setPlannedHole(const Eigen::Vector3d& entry_mm, const Eigen::Vector3d& direction);
  void setGuidance(guidance::Indicator head, guidance::Indicator shaft);
  void setDrill(const std::optional<geometry::Rigid3>& femur_from_drill);
  void setIrSpheres(const std::vector<Eigen::Vector3d>& centres_mm, double radius_mm);  // femur frame
  void setDepthPoints(const std::vector<Eigen::Vector3d>& points_mm);     // femur frame
  void setObstaclePoints(const std::vector<Eigen::Vector3d>& points_mm);  // femur frame
  std::size_t depthPointCount() const { return depth_points_; }
  std::size_t obstaclePointCount() const { return obstacle_points_; }
  void setFiducials(const std::vector<Eigen::Vector3d>& points_mm, int selected = -1);
  void setCaption(const std::string& text);  // top-left text

  // Looks at the femoral head (or the model's centre) from the anterior, the lateral side, or from behind the
  // planned entry along the planned direction. The anatomy gives the directions; without it, the model's axes.
  void applyCamera(CameraPreset preset);

 private:
  struct Actors;
  std::unique_ptr<Actors> a_;
  std::size_t depth_points_ = 0, obstacle_points_ = 0;
};

}  // namespace hipnav::ui
