// The VTK view: femur, drill and arrow placed by the stream's transforms, the arrow's head and shaft coloured by
// their states, a status text (connection, stage, errors, update rate and age), keyboard commands. All VTK calls
// on this (the GUI) thread; the socket is drained on a 16 ms timer without blocking.
#include "viewer.h"

#include <vtkActor.h>
#include <vtkCallbackCommand.h>
#include <vtkCellArray.h>
#include <vtkCylinderSource.h>
#include <vtkInteractorStyleTrackballCamera.h>
#include <vtkMatrix4x4.h>
#include <vtkNew.h>
#include <vtkObjectFactory.h>
#include <vtkPNGWriter.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkPolyDataMapper.h>
#include <vtkProperty.h>
#include <vtkRenderWindow.h>
#include <vtkRenderWindowInteractor.h>
#include <vtkRenderer.h>
#include <vtkTextActor.h>
#include <vtkTextProperty.h>
#include <vtkTransform.h>
#include <vtkTransformPolyDataFilter.h>
#include <vtkWindowToImageFilter.h>

#include <cstdio>
#include <deque>
#include <iostream>
#include <sstream>

#include "base/time.h"
#include "streaming/igtl_codec.h"

namespace hipnav::headset {
namespace {

using streaming::ArrowState;

vtkSmartPointer<vtkPolyData> toPolyData(const model::TriangleMesh& mesh, const std::vector<int>& triangles) {
  vtkNew<vtkPoints> points;
  for (const Eigen::Vector3d& v : mesh.vertices) points->InsertNextPoint(v.x(), v.y(), v.z());
  vtkNew<vtkCellArray> cells;
  for (int t : triangles) {
    const vtkIdType ids[3] = {mesh.triangles[t][0], mesh.triangles[t][1], mesh.triangles[t][2]};
    cells->InsertNextCell(3, ids);
  }
  auto poly = vtkSmartPointer<vtkPolyData>::New();
  poly->SetPoints(points);
  poly->SetPolys(cells);
  return poly;
}

vtkSmartPointer<vtkActor> actorFor(vtkPolyData* poly) {
  vtkNew<vtkPolyDataMapper> mapper;
  mapper->SetInputData(poly);
  auto actor = vtkSmartPointer<vtkActor>::New();
  actor->SetMapper(mapper);
  actor->VisibilityOff();
  return actor;
}

void place(vtkActor* actor, const std::optional<geometry::Rigid3>& pose) {
  if (!pose) {
    actor->VisibilityOff();
    return;
  }
  vtkNew<vtkMatrix4x4> m;
  const Eigen::Matrix4d a = pose->matrix();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m->SetElement(r, c, a(r, c));
  actor->SetUserMatrix(m);
  actor->VisibilityOn();
}

void colour(vtkActor* actor, ArrowState state) {
  switch (state) {
    case ArrowState::green: actor->GetProperty()->SetColor(0.1, 0.85, 0.2); break;
    case ArrowState::red: actor->GetProperty()->SetColor(0.9, 0.1, 0.1); break;
    case ArrowState::not_tracked: actor->GetProperty()->SetColor(0.55, 0.55, 0.55); break;
  }
}

// Keys for the workflow instead of the trackball style's own (r, s, t, ... would reset, shade, ...).
class CommandStyle : public vtkInteractorStyleTrackballCamera {
 public:
  static CommandStyle* New();
  vtkTypeMacro(CommandStyle, vtkInteractorStyleTrackballCamera)
  std::function<bool(const std::string&)> on_key;  // true: handled
  void OnChar() override {
    const char* key = this->Interactor->GetKeySym();
    if (key && on_key && on_key(key)) return;
    vtkInteractorStyleTrackballCamera::OnChar();
  }
};
vtkStandardNewMacro(CommandStyle);

struct Viewer {
  Viewer(streaming::HeadsetClient& c, ViewerOptions o) : client(c), options(std::move(o)) {}
  streaming::HeadsetClient& client;
  ViewerOptions options;
  vtkNew<vtkRenderer> renderer;
  vtkNew<vtkRenderWindow> window;
  vtkNew<vtkRenderWindowInteractor> interactor;
  vtkNew<vtkTextActor> text;
  vtkSmartPointer<vtkActor> femur, head, shaft, drill;
  bool have_femur = false, have_arrow = false;
  std::optional<streaming::HeadsetUpdate> last;
  TimePoint last_at{};
  std::deque<TimePoint> arrivals;  // the last second's, for the rate
  long updates = 0;
  std::string last_reply;
  bool done = false;
  int exit_code = 0;

  void buildModels() {
    const auto& models = client.models();
    if (!have_femur) {
      if (auto it = models.find(streaming::kFemurModelName); it != models.end()) {
        std::vector<int> all(it->second.triangles.size());
        for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
        femur = actorFor(toPolyData(it->second, all));
        femur->GetProperty()->SetColor(0.93, 0.89, 0.78);
        renderer->AddActor(femur);
        have_femur = true;
      }
    }
    if (!have_arrow) {
      if (auto it = models.find(streaming::kArrowModelName); it != models.end()) {
        // The head is the front quarter of the arrow's length (+z is forward; the tip is the largest z).
        const model::TriangleMesh& m = it->second;
        double z0 = 0, z1 = 0;
        for (std::size_t i = 0; i < m.vertices.size(); ++i) {
          z0 = i ? std::min(z0, m.vertices[i].z()) : m.vertices[i].z();
          z1 = i ? std::max(z1, m.vertices[i].z()) : m.vertices[i].z();
        }
        std::vector<int> front, back;
        for (std::size_t t = 0; t < m.triangles.size(); ++t) {
          const double z = (m.vertices[m.triangles[t][0]].z() + m.vertices[m.triangles[t][1]].z() + m.vertices[m.triangles[t][2]].z()) / 3;
          (z > z0 + 0.75 * (z1 - z0) ? front : back).push_back(static_cast<int>(t));
        }
        head = actorFor(toPolyData(m, front));
        shaft = actorFor(toPolyData(m, back));
        renderer->AddActor(head);
        renderer->AddActor(shaft);
        have_arrow = true;
      }
    }
  }

  void drain() {
    while (client.connected()) {
      std::optional<streaming::HeadsetUpdate> u = client.receiveUpdate(0.0);
      if (!u) break;
      const TimePoint now = Clock::now();
      arrivals.push_back(now);
      while (!arrivals.empty() && now - arrivals.front() > std::chrono::seconds(1)) arrivals.pop_front();
      last = std::move(*u);
      last_at = now;
      ++updates;
    }
    if (!client.replies().empty()) {
      last_reply = client.replies().back();
      client.replies().clear();
    }
    buildModels();
    if (last) {
      if (femur) place(femur, last->state.anchor_from_femur);
      if (head) {
        place(head, last->state.anchor_from_arrow);
        place(shaft, last->state.anchor_from_arrow);
        // Stale guidance or a dropped connection: grey, never the last green.
        const bool connected = client.connected();
        const double age_s = toSeconds(Clock::now() - last_at);
        colour(head, streaming::displayedArrowState(last->state.head, connected, age_s));
        colour(shaft, streaming::displayedArrowState(last->state.shaft, connected, age_s));
      }
      place(drill, last->state.anchor_from_drill);
    }
    std::ostringstream t;
    t.setf(std::ios::fixed);
    t.precision(1);
    t << (client.connected() ? "connected to " + options.server : "disconnected: " + client.lastError()) << "\n";
    if (last) {
      const streaming::StreamUpdate& s = last->state;
      t << "stage " << s.stage << " " << s.stage_name << (s.navigating ? " (navigating)" : "") << "\n"
        << "head " << streaming::arrowStateName(s.head) << ", shaft " << streaming::arrowStateName(s.shaft);
      if (s.position_error_mm) t << "   position " << *s.position_error_mm << " mm";
      if (s.angle_error_deg) t << ", angle " << *s.angle_error_deg << " deg";
      if (!s.reason.empty()) t << "\n" << s.reason.substr(0, 90);
      t << "\nupdate " << s.sequence << ": " << arrivals.size() << "/s, last " << toMilliseconds(Clock::now() - last_at)
        << " ms ago"
        << (!client.connected() || toSeconds(Clock::now() - last_at) > streaming::kMaxGuidanceAgeS ? " (stale: arrow grey)" : "");
    } else {
      t << "waiting for the first update";
    }
    if (!last_reply.empty()) t << "\n" << last_reply.substr(0, 110);
    t << "\nkeys: p pair, n next, b back, g register, o touch, v navigate, u status, q quit";
    text->SetInput(t.str().c_str());
    if (updates == 1 && have_femur) renderer->ResetCamera();
    window->Render();
    if (!options.screenshot.empty() && (updates >= options.count || !client.connected())) finish();
  }

  void finish() {
    if (done) return;
    done = true;
    if (!options.screenshot.empty()) {
      if (updates < options.count) {
        std::cerr << "headset: " << updates << " of " << options.count << " updates before the connection ended\n";
        exit_code = 1;
      }
      renderer->ResetCamera();
      window->Render();
      vtkNew<vtkWindowToImageFilter> grab;
      grab->SetInput(window);
      grab->Update();
      vtkNew<vtkPNGWriter> writer;
      writer->SetFileName(options.screenshot.c_str());
      writer->SetInputConnection(grab->GetOutputPort());
      writer->Write();
      std::cerr << "headset: " << updates << " updates; view written to " << options.screenshot << '\n';
    }
    interactor->TerminateApp();
  }

  bool key(const std::string& k) {
    static const std::map<std::string, std::string> commands = {{"n", "next"},     {"b", "back"},    {"g", "register"},
                                                                {"o", "touch"},    {"v", "navigate"}, {"u", "status"}};
    if (k == "p") {
      if (!options.pair_code.empty()) client.send("pair " + options.pair_code);
      return true;
    }
    if (auto it = commands.find(k); it != commands.end()) {
      client.send(it->second);
      return true;
    }
    return false;  // q, e, mouse keys: the default style
  }
};

}  // namespace

int runViewer(streaming::HeadsetClient& client, const ViewerOptions& options) {
  Viewer v(client, options);
  vtkNew<vtkCylinderSource> cylinder;  // the drill: along +z, the tip at the origin, 150 mm long
  cylinder->SetRadius(1.5);
  cylinder->SetHeight(150);
  cylinder->SetResolution(16);
  vtkNew<vtkTransform> along_z;
  along_z->Translate(0, 0, -75);
  along_z->RotateX(90);
  vtkNew<vtkTransformPolyDataFilter> drill_shape;
  drill_shape->SetInputConnection(cylinder->GetOutputPort());
  drill_shape->SetTransform(along_z);
  drill_shape->Update();
  v.drill = actorFor(drill_shape->GetOutput());
  v.drill->GetProperty()->SetColor(0.7, 0.75, 0.85);
  v.renderer->AddActor(v.drill);
  v.text->GetTextProperty()->SetFontSize(16);
  v.text->SetDisplayPosition(10, 10);
  v.renderer->AddViewProp(v.text);
  v.renderer->SetBackground(0.08, 0.09, 0.12);
  v.window->AddRenderer(v.renderer);
  v.window->SetSize(options.width, options.height);
  v.window->SetWindowName("hipnav-headset");
  v.interactor->SetRenderWindow(v.window);
  vtkNew<CommandStyle> style;
  style->on_key = [&v](const std::string& k) { return v.key(k); };
  v.interactor->SetInteractorStyle(style);
  v.interactor->Initialize();
  vtkNew<vtkCallbackCommand> tick;
  tick->SetClientData(&v);
  tick->SetCallback([](vtkObject*, unsigned long, void* data, void*) { static_cast<Viewer*>(data)->drain(); });
  v.interactor->AddObserver(vtkCommand::TimerEvent, tick);
  v.interactor->CreateRepeatingTimer(16);
  v.window->Render();
  v.interactor->Start();
  return v.exit_code;
}

}  // namespace hipnav::headset
