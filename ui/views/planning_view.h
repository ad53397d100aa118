// Planning: the femur with its head sphere, neck and shaft axes, the planned hole as the arrow and the fiducials.
// A click on the surface places what the mode says (the entry, the direction's aim, a fiducial); spin boxes set
// inclination, version and the axis's offset from the head's centre; the clinical checks update with every edit; undo/redo; save.
#pragma once

#include <QWidget>
#include <memory>

#include "views/plan_document.h"

class QVTKOpenGLNativeWidget;
class QComboBox;
class QDoubleSpinBox;
class QLabel;
class QListWidget;

namespace hipnav::ui {

class NavigationScene;

class PlanningView : public QWidget {
  Q_OBJECT
 public:
  enum class ClickMode { entry, aim, fiducial };
  explicit PlanningView(PlanDocument& document, QWidget* parent = nullptr);
  ~PlanningView() override;

  void setClickMode(ClickMode mode);
  // What a click at this widget position does (the mouse handler calls it too). Returns false when the click
  // missed the femur.
  bool clickAt(const QPoint& position);
  QVTKOpenGLNativeWidget* view() const { return view_; }
  NavigationScene& scene() const { return *scene_; }
  QString readouts() const;  // the checks' text, as shown

 private:
  void refresh();
  bool eventFilter(QObject* watched, QEvent* event) override;

  PlanDocument& doc_;
  std::unique_ptr<NavigationScene> scene_;
  QVTKOpenGLNativeWidget* view_ = nullptr;
  QComboBox* mode_ = nullptr;
  QDoubleSpinBox* inclination_ = nullptr;
  QDoubleSpinBox* version_ = nullptr;
  QDoubleSpinBox* offset_anterior_ = nullptr;
  QDoubleSpinBox* offset_superior_ = nullptr;
  QLabel* checks_ = nullptr;
  QListWidget* fiducials_ = nullptr;
  QPoint press_;
  bool updating_ = false;
  int shown_generation_ = 0;  // the document's plan whose femur the scene holds
};

}  // namespace hipnav::ui
