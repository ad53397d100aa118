#include "scene/vtk_mesh.h"

#include <vtkActor.h>
#include <vtkCellArray.h>
#include <vtkCylinderSource.h>
#include <vtkMatrix4x4.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkPolyDataMapper.h>
#include <vtkProperty.h>
#include <vtkTransform.h>
#include <vtkTransformPolyDataFilter.h>

#include "streaming/hologram.h"

namespace hipnav::ui {

vtkSmartPointer<vtkPolyData> toPolyData(const model::TriangleMesh& mesh, const std::vector<int>& triangles) {
  auto points = vtkSmartPointer<vtkPoints>::New();
  points->SetNumberOfPoints(static_cast<vtkIdType>(mesh.vertices.size()));
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i)
    points->SetPoint(static_cast<vtkIdType>(i), mesh.vertices[i].x(), mesh.vertices[i].y(), mesh.vertices[i].z());
  auto cells = vtkSmartPointer<vtkCellArray>::New();
  auto add = [&](std::size_t t) {
    const vtkIdType ids[3] = {mesh.triangles[t][0], mesh.triangles[t][1], mesh.triangles[t][2]};
    cells->InsertNextCell(3, ids);
  };
  if (triangles.empty())
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) add(t);
  else
    for (int t : triangles) add(static_cast<std::size_t>(t));
  auto poly = vtkSmartPointer<vtkPolyData>::New();
  poly->SetPoints(points);
  poly->SetPolys(cells);
  return poly;
}

vtkSmartPointer<vtkPolyData> pointsPolyData(const std::vector<Eigen::Vector3d>& points) {
  auto pts = vtkSmartPointer<vtkPoints>::New();
  auto verts = vtkSmartPointer<vtkCellArray>::New();
  for (const Eigen::Vector3d& p : points) {
    const vtkIdType id = pts->InsertNextPoint(p.x(), p.y(), p.z());
    verts->InsertNextCell(1, &id);
  }
  auto poly = vtkSmartPointer<vtkPolyData>::New();
  poly->SetPoints(pts);
  poly->SetVerts(verts);
  return poly;
}

vtkSmartPointer<vtkMatrix4x4> toVtkMatrix(const geometry::Rigid3& pose) {
  auto m = vtkSmartPointer<vtkMatrix4x4>::New();
  const Eigen::Matrix4d a = pose.matrix();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m->SetElement(r, c, a(r, c));
  return m;
}

vtkSmartPointer<vtkActor> makeActor(vtkPolyData* poly, const std::array<double, 3>& rgb) {
  auto mapper = vtkSmartPointer<vtkPolyDataMapper>::New();
  mapper->SetInputData(poly);
  auto actor = vtkSmartPointer<vtkActor>::New();
  actor->SetMapper(mapper);
  actor->GetProperty()->SetColor(rgb[0], rgb[1], rgb[2]);
  return actor;
}

void place(vtkActor* actor, const std::optional<geometry::Rigid3>& pose) {
  if (!pose) {
    actor->VisibilityOff();
    return;
  }
  actor->SetUserMatrix(toVtkMatrix(*pose));
  actor->VisibilityOn();
}

ArrowParts splitArrow(const model::TriangleMesh& arrow) {
  double z0 = 0, z1 = 0;
  for (std::size_t i = 0; i < arrow.vertices.size(); ++i) {
    z0 = i ? std::min(z0, arrow.vertices[i].z()) : arrow.vertices[i].z();
    z1 = i ? std::max(z1, arrow.vertices[i].z()) : arrow.vertices[i].z();
  }
  ArrowParts parts;
  for (std::size_t t = 0; t < arrow.triangles.size(); ++t) {
    double z = 0;
    for (int k = 0; k < 3; ++k) z += arrow.vertices[arrow.triangles[t][k]].z() / 3;
    (z > z0 + 0.75 * (z1 - z0) ? parts.head : parts.shaft).push_back(static_cast<int>(t));
  }
  return parts;
}

vtkSmartPointer<vtkPolyData> drillShape() {
  vtkNew<vtkCylinderSource> cylinder;
  cylinder->SetRadius(1.5);
  cylinder->SetHeight(150);
  cylinder->SetResolution(16);
  vtkNew<vtkTransform> along_z;
  along_z->Translate(0, 0, -75);
  along_z->RotateX(90);
  vtkNew<vtkTransformPolyDataFilter> shape;
  shape->SetInputConnection(cylinder->GetOutputPort());
  shape->SetTransform(along_z);
  shape->Update();
  return shape->GetOutput();
}

std::array<double, 3> indicatorColour(guidance::Indicator indicator) { return streaming::arrowColour(streaming::arrowState(indicator)); }

}  // namespace hipnav::ui
