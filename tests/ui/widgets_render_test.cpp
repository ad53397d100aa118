// The bullseye and the live plot drawn at a fixed size: marks where the errors put them, in the state's colour,
// and each against its baseline.
#include <gtest/gtest.h>

#include <QImage>
#include <cmath>

#include "baseline.h"
#include "widgets/bullseye_widget.h"
#include "widgets/depth_image_widget.h"
#include "widgets/strip_chart.h"

namespace hipnav::ui {
namespace {

using hipnav::testing::compareWithBaseline;
using hipnav::testing::fromQImage;

guidance::GuidanceState tracked(double u_mm, double v_mm, double u_deg, double v_deg, double position_threshold_mm, double angle_threshold_deg) {
  guidance::GuidanceState s;
  guidance::DrillErrors e;
  e.bullseye_mm = {u_mm, v_mm};
  e.bullseye_deg = {u_deg, v_deg};
  e.position_error_mm = std::hypot(u_mm, v_mm);
  e.angle_error_deg = std::hypot(u_deg, v_deg);
  s.errors = e;
  s.head = e.position_error_mm <= position_threshold_mm ? guidance::Indicator::green : guidance::Indicator::red;
  s.shaft = e.angle_error_deg <= angle_threshold_deg ? guidance::Indicator::green : guidance::Indicator::red;
  return s;
}

TEST(WidgetsRender, TheBullseyePutsTheTipWhereItsOffsetIsInItsStateColour) {
  BullseyeWidget w;
  w.setThresholds(3.0, 2.5);
  w.resize(260, 260);
  // Tip 3 mm along +u: on the threshold circle, right of the centre; the axis 5 degrees along +v: twice the
  // threshold, above the centre.
  w.setState(tracked(3.0, 0.0, 0.0, 5.0, 3.0, 2.5));
  const QImage image = w.grab().toImage();
  const double side = std::min(260, 260 - 36), rim = side / 2 - 8, ring = rim / 4;
  const QPointF c(130, 8 + side / 2);
  const QColor tip = image.pixelColor((c + QPointF(ring, 0)).toPoint());
  EXPECT_GT(tip.green(), 2 * tip.red()) << "the tip within 3 mm is green";
  const QColor axis = image.pixelColor((c + QPointF(0, -2 * ring)).toPoint());
  EXPECT_GT(axis.red(), 2 * axis.green()) << "the axis 5 degrees off is red";
  EXPECT_EQ(compareWithBaseline(fromQImage(image), "bullseye_green_tip_red_axis"), "");
  w.setState(guidance::GuidanceState{guidance::Indicator::not_tracked, guidance::Indicator::not_tracked, std::nullopt, "femur: stale", std::nullopt, std::nullopt});
  EXPECT_EQ(compareWithBaseline(fromQImage(w.grab().toImage()), "bullseye_not_tracked"), "");
}

TEST(WidgetsRender, TheStripChartKeepsItsWindowAndBreaksAtNotTracked) {
  StripChart chart("Tip / axis error", "mm, °");
  const int tip = chart.addSeries("tip mm", QColor(86, 180, 233));
  const int axis = chart.addSeries("axis °", QColor(230, 159, 0));
  chart.setThreshold(3.0);
  chart.setWindow(10);
  for (int i = 0; i <= 300; ++i) {
    const double t = i / 20.0;  // 15 s at 20 Hz
    const bool lost = t > 8 && t < 9;
    chart.append(tip, t, lost ? NAN : 6 * std::exp(-t / 4));
    chart.append(axis, t, lost ? NAN : 4 * std::exp(-t / 5));
  }
  EXPECT_EQ(chart.size(tip), 201u) << "only the last 10 s are kept";
  chart.resize(420, 140);
  EXPECT_EQ(compareWithBaseline(fromQImage(chart.grab().toImage()), "strip_chart_errors"), "");
}

// A click on the depth image picks the point under it (the median depth there, pushed 20 mm along the ray); a
// click where there is no depth picks nothing; the ROI is drawn as its projected circle.
TEST(WidgetsRender, TheDepthImagePicksThePointUnderTheClick) {
  sensors::DepthFrame d;
  d.intrinsics = {640, 480, 570.3, 570.3, 319.5, 239.5, {}};
  d.depth_mm = sensors::ImageU16(640, 480);
  for (int row = 0; row < 480; ++row)
    for (int col = 0; col < 640; ++col) d.depth_mm.at(row, col) = col < 40 ? 0 : 700;
  DepthImageWidget w;
  w.resize(640, 480);
  w.setFrame(std::make_shared<sensors::Frame>(d));
  const auto centre = w.pick(QPointF(320, 240));
  ASSERT_TRUE(centre.has_value());
  EXPECT_NEAR(centre->x(), 0, 1e-9);
  EXPECT_NEAR(centre->z(), 720, 1e-9);
  const auto right = w.pick(QPointF(420, 240));
  ASSERT_TRUE(right.has_value());
  const Eigen::Vector3d surface(100 * 700 / 570.3, 0, 700);
  EXPECT_NEAR((*right - (surface + 20 * surface.normalized())).norm(), 0, 1e-6);
  EXPECT_FALSE(w.pick(QPointF(10, 240)).has_value()) << "no depth there";
  EXPECT_FALSE(w.pick(QPointF(700, 240)).has_value()) << "outside the widget's image";
  // The ROI: a 70 mm sphere 720 mm deep outlines a 56 px circle about the image centre.
  w.setRoi(registration::RoiSphere{{0, 0, 720}, 70});
  const QImage image = w.grab().toImage();
  const QColor on_circle = image.pixelColor(320 + static_cast<int>(std::lround(570.3 * 70 / std::sqrt(720.0 * 720 - 70 * 70))), 240);
  EXPECT_GT(on_circle.red(), 180);
  EXPECT_LT(on_circle.blue(), 120) << "yellow";
}

}  // namespace
}  // namespace hipnav::ui
