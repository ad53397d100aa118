// Charts of the post-operative review (the seed's Figures 6-8): box plots per group and scatter plots with
// threshold circles, drawn with cairo into PNG and SVG. Cairo rather than VTK's charts because core must run
// without a display and Debian's VTK 9.1 renders only through GLX (no EGL or OSMesa build).
#pragma once

#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <string>
#include <vector>

namespace hipnav::evaluation {

using Rgb = std::array<double, 3>;  // 0..1
// A palette that stays distinct for colour-blind readers (Okabe-Ito), one colour per group in order.
Rgb groupColour(std::size_t index);

// One panel of box plots: a box per group (quartiles, median, mean as a diamond, Tukey whiskers to the furthest
// values within 1.5 IQR, values beyond them as open circles), with optional horizontal reference lines.
struct BoxPanel {
  std::string title, y_label;
  std::vector<std::string> names;          // one per box
  std::vector<std::vector<double>> values; // one per box; NaN values are left out
  std::vector<double> reference_lines;     // e.g. 0 for signed errors, a threshold for absolute ones
};

struct ScatterSeries {
  std::string name;
  std::vector<Eigen::Vector2d> points;
};

struct ReferenceCircle {
  double radius = 0;  // centred on the origin
  std::string label;
  bool dashed = false;
};

// One panel of scatter points (a series per group) around the origin with reference circles, equal axis scales.
struct ScatterPanel {
  std::string title, x_label, y_label;
  std::vector<ScatterSeries> series;
  std::vector<ReferenceCircle> circles;
};

struct Figure {
  std::vector<BoxPanel> box_panels;         // laid out left to right, then
  std::vector<ScatterPanel> scatter_panels;
  int panel_width_px = 480, panel_height_px = 420;
};

// Writes STEM.png and STEM.svg. Throws FileError naming the file when it cannot be written, InvalidInput for a
// figure without panels or a panel whose names and values differ in count.
void writeFigure(const Figure& figure, const std::filesystem::path& stem);

// "Nice" axis ticks (1, 2 or 5 times a power of ten) covering [lo, hi]: about `count` of them.
std::vector<double> niceTicks(double lo, double hi, int count);

}  // namespace hipnav::evaluation
