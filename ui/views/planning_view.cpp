#include "views/planning_view.h"

#include <QComboBox>
#include <QDoubleSpinBox>
#include <QFormLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QLabel>
#include <QListWidget>
#include <QMouseEvent>
#include <QPushButton>
#include <QVBoxLayout>
#include <QVTKOpenGLNativeWidget.h>
#include <vtkCellPicker.h>
#include <vtkGenericOpenGLRenderWindow.h>
#include <vtkRenderer.h>

#include "scene/navigation_scene.h"

namespace hipnav::ui {

PlanningView::PlanningView(PlanDocument& document, QWidget* parent)
    : QWidget(parent), doc_(document), scene_(std::make_unique<NavigationScene>()) {
  view_ = new QVTKOpenGLNativeWidget(this);
  vtkNew<vtkGenericOpenGLRenderWindow> window;
  window->SetMultiSamples(0);  // 8x MSAA costs most of a frame in software rendering; FXAA smooths the edges instead
  scene_->renderer()->UseFXAAOn();
  view_->setRenderWindow(window);
  scene_->attach(window);
  view_->installEventFilter(this);
  view_->setMinimumSize(400, 300);

  auto* side = new QVBoxLayout;
  auto* edit = new QGroupBox(tr("Guide hole"));
  auto* form = new QFormLayout(edit);
  mode_ = new QComboBox;
  mode_->addItems({tr("Click places the entry"), tr("Click aims the direction"), tr("Click adds a fiducial")});
  mode_->setToolTip(tr("What a click on the femur does (a drag turns the view)"));
  form->addRow(mode_);
  inclination_ = new QDoubleSpinBox;
  inclination_->setRange(0, 90);
  inclination_->setDecimals(1);
  inclination_->setSingleStep(0.5);
  inclination_->setSuffix(" °");
  inclination_->setToolTip(tr("180° minus the stem-shaft angle, in the coronal plane; larger is more varus"));
  version_ = new QDoubleSpinBox;
  version_->setRange(-60, 60);
  version_->setDecimals(1);
  version_->setSingleStep(0.5);
  version_->setSuffix(" °");
  version_->setToolTip(tr("In the transverse plane from medial; positive is anteversion"));
  form->addRow(tr("Inclination"), inclination_);
  form->addRow(tr("Version"), version_);
  // The axis's offset from the head's centre: the entry moves across the direction, which stays.
  for (QDoubleSpinBox** box : {&offset_anterior_, &offset_superior_}) {
    *box = new QDoubleSpinBox;
    (*box)->setRange(-30, 30);
    (*box)->setDecimals(1);
    (*box)->setSingleStep(0.5);
    (*box)->setSuffix(" mm");
    (*box)->setKeyboardTracking(false);  // one edit when the value is entered, not one per keystroke
  }
  offset_anterior_->setToolTip(tr("Where the axis passes the femoral head's centre: + anterior of it"));
  offset_superior_->setToolTip(tr("Where the axis passes the femoral head's centre: + superior of it"));
  form->addRow(tr("Offset anterior"), offset_anterior_);
  form->addRow(tr("Offset superior"), offset_superior_);
  side->addWidget(edit);

  auto* checks = new QGroupBox(tr("Checks"));
  auto* checks_layout = new QVBoxLayout(checks);
  checks_ = new QLabel;
  checks_->setTextFormat(Qt::RichText);
  checks_->setWordWrap(true);
  checks_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  checks_layout->addWidget(checks_);
  side->addWidget(checks);

  auto* fid = new QGroupBox(tr("Fiducials"));
  auto* fid_layout = new QVBoxLayout(fid);
  fiducials_ = new QListWidget;
  fiducials_->setToolTip(tr("Select one and click the femur (any mode) to move it"));
  fid_layout->addWidget(fiducials_);
  auto* remove = new QPushButton(tr("Remove selected"));
  fid_layout->addWidget(remove);
  side->addWidget(fid, 1);

  auto* layout = new QHBoxLayout(this);
  layout->addWidget(view_, 1);
  auto* panel = new QWidget;
  panel->setLayout(side);
  panel->setFixedWidth(300);
  layout->addWidget(panel);

  connect(&doc_, &PlanDocument::changed, this, &PlanningView::refresh);
  connect(mode_, qOverload<int>(&QComboBox::currentIndexChanged), this, [this](int) { fiducials_->clearSelection(); });
  auto angles = [this] {
    if (!updating_) doc_.setAngles(inclination_->value(), version_->value());
  };
  connect(inclination_, qOverload<double>(&QDoubleSpinBox::valueChanged), this, angles);
  connect(version_, qOverload<double>(&QDoubleSpinBox::valueChanged), this, angles);
  auto offset = [this] {
    if (!updating_) doc_.setAxisOffset(offset_anterior_->value(), offset_superior_->value());
  };
  connect(offset_anterior_, qOverload<double>(&QDoubleSpinBox::valueChanged), this, offset);
  connect(offset_superior_, qOverload<double>(&QDoubleSpinBox::valueChanged), this, offset);
  connect(remove, &QPushButton::clicked, this, [this] { doc_.removeFiducial(fiducials_->currentRow()); });
  connect(fiducials_, &QListWidget::currentRowChanged, this, [this](int row) {
    if (!updating_) {
      std::vector<Eigen::Vector3d> points;
      for (const plan::Fiducial& f : doc_.plan().fiducials) points.push_back(f.position_mm);
      scene_->setFiducials(points, row);
      view_->renderWindow()->Render();
    }
  });
  refresh();
}

PlanningView::~PlanningView() = default;

void PlanningView::setClickMode(ClickMode mode) { mode_->setCurrentIndex(static_cast<int>(mode)); }

bool PlanningView::eventFilter(QObject* watched, QEvent* event) {
  if (watched == view_ && event->type() == QEvent::MouseButtonPress) {
    press_ = static_cast<QMouseEvent*>(event)->pos();
  } else if (watched == view_ && event->type() == QEvent::MouseButtonRelease) {
    auto* mouse = static_cast<QMouseEvent*>(event);
    // A click, not the end of a drag that turned the view.
    if (mouse->button() == Qt::LeftButton && (mouse->pos() - press_).manhattanLength() <= 3) clickAt(mouse->pos());
  }
  return QWidget::eventFilter(watched, event);
}

bool PlanningView::clickAt(const QPoint& position) {
  if (!doc_.loaded()) return false;
  vtkNew<vtkCellPicker> picker;
  picker->SetTolerance(0.0005);
  const double ratio = view_->devicePixelRatioF();
  const double x = position.x() * ratio, y = (view_->height() - 1 - position.y()) * ratio;
  if (!picker->Pick(x, y, 0, scene_->renderer()) || picker->GetCellId() < 0) return false;
  const double* p = picker->GetPickPosition();
  const Eigen::Vector3d point(p[0], p[1], p[2]);
  const int fiducial = fiducials_->currentRow();
  if (fiducial >= 0 && fiducials_->selectionModel()->hasSelection()) doc_.setFiducial(fiducial, point);
  else if (mode_->currentIndex() == 0) doc_.setEntry(point);
  else if (mode_->currentIndex() == 1) doc_.aimAt(point);
  else doc_.addFiducial(point);
  return true;
}

QString PlanningView::readouts() const { return checks_->text(); }

void PlanningView::refresh() {
  if (!doc_.loaded()) {
    checks_->setText(tr("No plan open"));
    return;
  }
  updating_ = true;
  const plan::Plan& p = doc_.plan();
  const plan::PlanReport& r = doc_.report();
  const bool new_plan = shown_generation_ != doc_.generation();
  if (new_plan) {
    scene_->setFemur(doc_.mesh());
    scene_->setAnatomy(doc_.anatomy());
  }
  scene_->setPlannedHole(p.entry_mm, p.direction);
  std::vector<Eigen::Vector3d> points;
  for (const plan::Fiducial& f : p.fiducials) points.push_back(f.position_mm);
  const int row = fiducials_->currentRow();
  fiducials_->clear();
  for (const plan::Fiducial& f : p.fiducials)
    fiducials_->addItem(QString("%1  (%2, %3, %4)").arg(QString::fromStdString(f.name)).arg(f.position_mm.x(), 0, 'f', 1)
                            .arg(f.position_mm.y(), 0, 'f', 1).arg(f.position_mm.z(), 0, 'f', 1));
  if (row >= 0 && row < fiducials_->count()) fiducials_->setCurrentRow(row);
  scene_->setFiducials(points, fiducials_->currentRow());
  inclination_->setValue(r.inclination_deg);
  version_->setValue(r.version_deg);
  version_->setEnabled(r.version_available);
  const Eigen::Vector2d offset = axisOffsetFromHeadCentre(doc_.anatomy(), p.entry_mm, p.direction);
  offset_anterior_->setValue(offset.x());
  offset_superior_->setValue(offset.y());
  QString html = QString("<b>%1</b><br>").arg(QString::fromStdString(p.name).toHtmlEscaped());
  html += tr("Stem-shaft angle %1° (CCD %2°)<br>").arg(r.stem_shaft_angle_deg, 0, 'f', 1).arg(doc_.anatomy().ccd_deg, 0, 'f', 1);
  html += tr("Inclination %1°, version %2<br>").arg(r.inclination_deg, 0, 'f', 1)
              .arg(r.version_available ? QString("%1°").arg(r.version_deg, 0, 'f', 1) : tr("n/a (no condyles)"));
  html += tr("Notching margin %1 mm (neck %2 mm)%3<br>").arg(r.neck.margin_mm, 0, 'f', 1).arg(r.neck.diameter_mm, 0, 'f', 1)
              .arg(r.neck.inside ? "" : tr(", <b>leaves the neck</b>"));
  html += tr("Entry %1 mm from the surface<br>").arg(r.entry_distance_to_surface_mm, 0, 'f', 2);
  if (r.predicted_tre_mm > 0) html += tr("Predicted TRE at the entry %1 mm<br>").arg(r.predicted_tre_mm, 0, 'f', 2);
  html += tr("Thresholds %1 mm / %2°").arg(p.position_threshold_mm, 0, 'f', 1).arg(p.angle_threshold_deg, 0, 'f', 1);
  for (const std::string& w : r.warnings) html += "<br><span style='color:#d35400'>⚠ " + QString::fromStdString(w).toHtmlEscaped() + "</span>";
  checks_->setText(html);
  if (new_plan) {
    scene_->applyCamera(CameraPreset::anterior);
    shown_generation_ = doc_.generation();
  }
  updating_ = false;
  view_->renderWindow()->Render();
}

}  // namespace hipnav::ui
