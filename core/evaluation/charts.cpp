#include "evaluation/charts.h"

#include <cairo-svg.h>
#include <cairo.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>

#include "base/error.h"
#include "base/file_io.h"
#include "evaluation/statistics.h"

namespace hipnav::evaluation {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr Rgb kInk{0.13, 0.13, 0.13};
constexpr Rgb kGrid{0.88, 0.88, 0.88};
constexpr Rgb kReference{0.45, 0.45, 0.45};

struct Rect {
  double x, y, w, h;
};

void setColour(cairo_t* cr, const Rgb& c, double alpha = 1.0) { cairo_set_source_rgba(cr, c[0], c[1], c[2], alpha); }

// Text anchored at (x, y): ax/ay 0 = left/top, 0.5 = centre, 1 = right/bottom; `angle` in radians.
void text(cairo_t* cr, const std::string& s, double x, double y, double ax, double ay, double size, bool bold = false,
          double angle = 0) {
  cairo_save(cr);
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
  cairo_text_extents_t e;
  cairo_text_extents(cr, s.c_str(), &e);
  cairo_font_extents_t f;
  cairo_font_extents(cr, &f);
  cairo_translate(cr, x, y);
  cairo_rotate(cr, angle);
  cairo_move_to(cr, -ax * e.x_advance, -ay * (f.ascent + f.descent) + f.ascent);
  setColour(cr, kInk);
  cairo_show_text(cr, s.c_str());
  cairo_restore(cr);
  cairo_new_path(cr);  // show_text leaves a current point; the next arc would join it with a line
}

double textWidth(cairo_t* cr, const std::string& s, double size) {
  cairo_save(cr);
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
  cairo_text_extents_t e;
  cairo_text_extents(cr, s.c_str(), &e);
  cairo_restore(cr);
  return e.x_advance;
}

std::string tickLabel(double v, double step) {
  std::ostringstream s;
  const int digits = step >= 1 ? 0 : static_cast<int>(std::ceil(-std::log10(step) - 1e-9));
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << (std::abs(v) < step * 1e-6 ? 0.0 : v);
  return s.str();
}

// Filled marker of a group: circle, square, triangle, diamond, then again.
void marker(cairo_t* cr, std::size_t group, double x, double y, double r) {
  switch (group % 4) {
    case 0:
      cairo_new_sub_path(cr);
      cairo_arc(cr, x, y, r, 0, 2 * kPi);
      break;
    case 1:
      cairo_rectangle(cr, x - 0.85 * r, y - 0.85 * r, 1.7 * r, 1.7 * r);
      break;
    case 2:
      cairo_move_to(cr, x, y - 1.15 * r);
      cairo_line_to(cr, x + r, y + 0.75 * r);
      cairo_line_to(cr, x - r, y + 0.75 * r);
      cairo_close_path(cr);
      break;
    default:
      cairo_move_to(cr, x, y - 1.2 * r);
      cairo_line_to(cr, x + r, y);
      cairo_line_to(cr, x, y + 1.2 * r);
      cairo_line_to(cr, x - r, y);
      cairo_close_path(cr);
  }
}

struct Axis {
  double lo, hi;
  std::vector<double> ticks;
};

Axis makeAxis(double lo, double hi, int count) {
  if (!(hi > lo)) {
    const double pad = std::max(1.0, std::abs(lo) * 0.1);
    lo = lo >= 0 ? std::max(0.0, lo - pad) : lo - pad;
    hi += pad;
  }
  Axis a{lo, hi, niceTicks(lo, hi, count)};
  if (lo >= 0) {  // no negative tick below an axis that starts at or above 0
    while (a.ticks.size() > 1 && a.ticks.front() < 0) a.ticks.erase(a.ticks.begin());
  }
  a.lo = std::min(a.lo, a.ticks.front());
  a.hi = std::max(a.hi, a.ticks.back());
  return a;
}

double tickStep(const Axis& a) { return a.ticks.size() > 1 ? a.ticks[1] - a.ticks[0] : 1.0; }

void panelFrame(cairo_t* cr, const Rect& plot, const std::string& title) {
  text(cr, title, plot.x + plot.w / 2, plot.y - 12, 0.5, 1, 13, true);
  cairo_set_line_width(cr, 1);
  setColour(cr, kInk);
  cairo_rectangle(cr, plot.x, plot.y, plot.w, plot.h);
  cairo_stroke(cr);
}

constexpr double kBoxLabelSpace = 60;  // under the plot: the group names and n

// The space under a box panel's plot: the usual, or the longest name written vertically when a name does not fit
// its box's slot (no two turned names can touch).
double boxLabelSpace(cairo_t* cr, const BoxPanel& p, double panel_width) {
  const double slot = (panel_width - 80) / static_cast<double>(std::max<std::size_t>(1, p.names.size()));
  double widest = 0;
  for (std::size_t i = 0; i < p.names.size(); ++i)
    widest = std::max(widest, textWidth(cr, p.names[i] + " (n " + std::to_string(p.values[i].size()) + ")", 11));
  for (const auto& name : p.names)
    if (textWidth(cr, name, 12) > slot * 0.95) return std::max(kBoxLabelSpace, widest + 16);
  return kBoxLabelSpace;
}

void drawBoxPanel(cairo_t* cr, const BoxPanel& p, const Rect& area) {
  const double label_space = boxLabelSpace(cr, p, area.w);
  const Rect plot{area.x + 64, area.y + 36, area.w - 80, area.h - 36 - label_space};
  double lo = INFINITY, hi = -INFINITY;
  std::vector<std::vector<double>> finite(p.values.size());
  for (std::size_t i = 0; i < p.values.size(); ++i)
    for (double v : p.values[i])
      if (std::isfinite(v)) {
        finite[i].push_back(v);
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
  for (double r : p.reference_lines) {
    lo = std::min(lo, r);
    hi = std::max(hi, r);
  }
  if (!std::isfinite(lo)) lo = hi = 0;
  // Absolute errors start at 0: padding must not push the axis below it.
  const Axis y = makeAxis(lo >= 0 ? std::max(0.0, lo - 0.04 * (hi - lo)) : lo - 0.04 * (hi - lo), hi + 0.04 * (hi - lo), 6);
  auto py = [&](double v) { return plot.y + plot.h * (y.hi - v) / (y.hi - y.lo); };

  cairo_set_line_width(cr, 1);
  for (double t : y.ticks) {
    setColour(cr, kGrid);
    cairo_move_to(cr, plot.x, py(t));
    cairo_line_to(cr, plot.x + plot.w, py(t));
    cairo_stroke(cr);
    text(cr, tickLabel(t, tickStep(y)), plot.x - 6, py(t), 1, 0.5, 11);
  }
  for (double r : p.reference_lines) {
    setColour(cr, kReference);
    const double dash[] = {5, 4};
    cairo_set_dash(cr, dash, 2, 0);
    cairo_move_to(cr, plot.x, py(r));
    cairo_line_to(cr, plot.x + plot.w, py(r));
    cairo_stroke(cr);
    cairo_set_dash(cr, nullptr, 0, 0);
  }
  text(cr, p.y_label, area.x + 14, plot.y + plot.h / 2, 0.5, 0.5, 12, false, -kPi / 2);

  const double slot = plot.w / static_cast<double>(std::max<std::size_t>(1, p.names.size()));
  for (std::size_t i = 0; i < p.names.size(); ++i) {
    const double cx = plot.x + slot * (static_cast<double>(i) + 0.5), half = std::min(40.0, slot * 0.28);
    if (label_space == kBoxLabelSpace) {
      text(cr, p.names[i], cx, plot.y + plot.h + 8, 0.5, 0, 12);
      text(cr, "n = " + std::to_string(finite[i].size()), cx, plot.y + plot.h + 26, 0.5, 0, 10);
    } else {  // vertical, reading upwards, ending just under its box
      text(cr, p.names[i] + " (n " + std::to_string(finite[i].size()) + ")", cx, plot.y + plot.h + 8, 1, 0.5, 11, false, -kPi / 2);
    }
    if (finite[i].empty()) continue;
    const Descriptive d = describe(finite[i]);
    const double iqr = d.q3 - d.q1;
    double whisker_lo = d.q1, whisker_hi = d.q3;
    for (double v : finite[i]) {
      if (v >= d.q1 - 1.5 * iqr) whisker_lo = std::min(whisker_lo, v);
      if (v <= d.q3 + 1.5 * iqr) whisker_hi = std::max(whisker_hi, v);
    }
    const Rgb c = groupColour(i);
    cairo_set_line_width(cr, 1.2);
    setColour(cr, kInk);
    for (auto [from, to] : {std::pair{d.q1, whisker_lo}, std::pair{d.q3, whisker_hi}}) {
      cairo_move_to(cr, cx, py(from));
      cairo_line_to(cr, cx, py(to));
      cairo_move_to(cr, cx - half / 2, py(to));
      cairo_line_to(cr, cx + half / 2, py(to));
    }
    cairo_stroke(cr);
    cairo_rectangle(cr, cx - half, py(d.q3), 2 * half, py(d.q1) - py(d.q3));
    setColour(cr, c, 0.35);
    cairo_fill_preserve(cr);
    setColour(cr, kInk);
    cairo_stroke(cr);
    cairo_set_line_width(cr, 2.2);
    cairo_move_to(cr, cx - half, py(d.median));
    cairo_line_to(cr, cx + half, py(d.median));
    cairo_stroke(cr);
    marker(cr, 3, cx, py(d.mean), 4);
    setColour(cr, kInk);
    cairo_fill(cr);
    cairo_set_line_width(cr, 1);
    for (double v : finite[i])
      if (v < whisker_lo || v > whisker_hi) {
        cairo_new_sub_path(cr);
        cairo_arc(cr, cx, py(v), 3.2, 0, 2 * kPi);
        cairo_stroke(cr);
      }
  }
  panelFrame(cr, plot, p.title);
}

void drawScatterPanel(cairo_t* cr, const ScatterPanel& p, const Rect& area) {
  // A square plot: the same scale on both axes, so circles are circles.
  const double side = std::min(area.w - 80, area.h - 36 - 56);
  const Rect plot{area.x + 64 + (area.w - 80 - side) / 2, area.y + 36, side, side};
  double extent = 0;
  for (const auto& s : p.series)
    for (const auto& q : s.points)
      if (q.allFinite()) extent = std::max(extent, q.cwiseAbs().maxCoeff());
  for (const auto& c : p.circles) extent = std::max(extent, c.radius);
  if (extent <= 0) extent = 1;
  const Axis a = makeAxis(-extent * 1.08, extent * 1.08, 6);
  const double lim = std::max(-a.lo, a.hi);
  auto px = [&](double v) { return plot.x + plot.w * (v + lim) / (2 * lim); };
  auto py = [&](double v) { return plot.y + plot.h * (lim - v) / (2 * lim); };

  cairo_set_line_width(cr, 1);
  for (double t : a.ticks) {
    if (std::abs(t) > lim) continue;
    setColour(cr, kGrid);
    cairo_move_to(cr, px(t), plot.y);
    cairo_line_to(cr, px(t), plot.y + plot.h);
    cairo_move_to(cr, plot.x, py(t));
    cairo_line_to(cr, plot.x + plot.w, py(t));
    cairo_stroke(cr);
    text(cr, tickLabel(t, tickStep(a)), px(t), plot.y + plot.h + 5, 0.5, 0, 11);
    text(cr, tickLabel(t, tickStep(a)), plot.x - 6, py(t), 1, 0.5, 11);
  }
  setColour(cr, kReference);
  cairo_move_to(cr, px(0), plot.y);
  cairo_line_to(cr, px(0), plot.y + plot.h);
  cairo_move_to(cr, plot.x, py(0));
  cairo_line_to(cr, plot.x + plot.w, py(0));
  cairo_stroke(cr);
  text(cr, p.x_label, plot.x + plot.w / 2, plot.y + plot.h + 24, 0.5, 0, 12);
  text(cr, p.y_label, area.x + 14, plot.y + plot.h / 2, 0.5, 0.5, 12, false, -kPi / 2);

  cairo_save(cr);
  cairo_rectangle(cr, plot.x, plot.y, plot.w, plot.h);
  cairo_clip(cr);
  for (const auto& c : p.circles) {
    cairo_set_line_width(cr, 1.4);
    setColour(cr, kReference);
    const double dash[] = {6, 4};
    if (c.dashed) cairo_set_dash(cr, dash, 2, 0);
    cairo_new_sub_path(cr);
    cairo_arc(cr, px(0), py(0), c.radius * plot.w / (2 * lim), 0, 2 * kPi);
    cairo_stroke(cr);
    cairo_set_dash(cr, nullptr, 0, 0);
    // The label just outside the circle, up and to the right.
    const double r = c.radius * plot.w / (2 * lim);
    text(cr, c.label, px(0) + r * 0.72 + 3, py(0) - r * 0.72 - 3, 0, 1, 10);
  }
  for (std::size_t s = 0; s < p.series.size(); ++s)
    for (const auto& q : p.series[s].points) {
      if (!q.allFinite()) continue;
      marker(cr, s, px(q.x()), py(q.y()), 3.6);
      setColour(cr, groupColour(s), 0.8);
      cairo_fill_preserve(cr);
      setColour(cr, kInk, 0.8);
      cairo_set_line_width(cr, 0.6);
      cairo_stroke(cr);
    }
  cairo_restore(cr);
  // Legend, top left inside the plot.
  double ly = plot.y + 12;
  for (std::size_t s = 0; s < p.series.size(); ++s, ly += 16) {
    marker(cr, s, plot.x + 12, ly, 4);
    setColour(cr, groupColour(s));
    cairo_fill(cr);
    text(cr, p.series[s].name, plot.x + 22, ly, 0, 0.5, 11);
  }
  panelFrame(cr, plot, p.title);
}

void drawFigure(cairo_t* cr, const Figure& f, int width, int height) {
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_rectangle(cr, 0, 0, width, height);
  cairo_fill(cr);
  double x = 0;
  for (const auto& p : f.box_panels) {
    drawBoxPanel(cr, p, {x, 0, double(f.panel_width_px), double(f.panel_height_px)});
    x += f.panel_width_px;
  }
  for (const auto& p : f.scatter_panels) {
    drawScatterPanel(cr, p, {x, 0, double(f.panel_width_px), double(f.panel_height_px)});
    x += f.panel_width_px;
  }
}

struct SurfaceDeleter {
  void operator()(cairo_surface_t* s) const { cairo_surface_destroy(s); }
};
struct ContextDeleter {
  void operator()(cairo_t* c) const { cairo_destroy(c); }
};

void render(cairo_surface_t* surface, const Figure& f, int width, int height, const std::filesystem::path& file) {
  std::unique_ptr<cairo_t, ContextDeleter> cr(cairo_create(surface));
  drawFigure(cr.get(), f, width, height);
  if (cairo_status(cr.get()) != CAIRO_STATUS_SUCCESS)
    throw FileError(file.string(), std::string("drawing failed: ") + cairo_status_to_string(cairo_status(cr.get())));
}

}  // namespace

Rgb groupColour(std::size_t index) {
  static const Rgb kOkabeIto[] = {{0.000, 0.447, 0.698}, {0.835, 0.369, 0.000}, {0.000, 0.620, 0.451},
                                  {0.800, 0.475, 0.655}, {0.902, 0.624, 0.000}, {0.337, 0.706, 0.914},
                                  {0.941, 0.894, 0.259}, {0.000, 0.000, 0.000}};
  return kOkabeIto[index % 8];
}

std::vector<double> niceTicks(double lo, double hi, int count) {
  if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi) || count < 1) return {lo};
  const double raw = (hi - lo) / count, magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  double step = magnitude;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * magnitude >= raw) {
      step = m * magnitude;
      break;
    }
  std::vector<double> ticks;
  for (double t = std::floor(lo / step) * step; t <= hi + step * 0.999; t += step) ticks.push_back(std::round(t / step) * step);
  return ticks;
}

void writeFigure(const Figure& f, const std::filesystem::path& stem) {
  const std::size_t panels = f.box_panels.size() + f.scatter_panels.size();
  if (panels == 0) throw InvalidInput(stem.string() + ": a figure needs at least one panel");
  for (const auto& p : f.box_panels)
    if (p.names.size() != p.values.size())
      throw InvalidInput(stem.string() + ": panel '" + p.title + "' has " + std::to_string(p.names.size()) +
                         " names for " + std::to_string(p.values.size()) + " boxes");
  double extra = 0;
  {
    std::unique_ptr<cairo_surface_t, SurfaceDeleter> scratch(cairo_image_surface_create(CAIRO_FORMAT_ARGB32, 1, 1));
    std::unique_ptr<cairo_t, ContextDeleter> cr(cairo_create(scratch.get()));
    for (const auto& p : f.box_panels) extra = std::max(extra, boxLabelSpace(cr.get(), p, f.panel_width_px) - kBoxLabelSpace);
  }
  Figure grown = f;
  grown.panel_height_px = f.panel_height_px + static_cast<int>(std::ceil(extra));
  const int width = f.panel_width_px * static_cast<int>(panels), height = grown.panel_height_px;

  // Rendered into memory and written whole (a failure never leaves half a figure beside a finished table).
  auto append = [](void* closure, const unsigned char* data, unsigned int length) {
    static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
    return CAIRO_STATUS_SUCCESS;
  };
  const std::filesystem::path png = std::filesystem::path(stem).concat(".png");
  std::string png_bytes;
  std::unique_ptr<cairo_surface_t, SurfaceDeleter> image(cairo_image_surface_create(CAIRO_FORMAT_ARGB32, width, height));
  render(image.get(), grown, width, height, png);
  if (cairo_surface_write_to_png_stream(image.get(), append, &png_bytes) != CAIRO_STATUS_SUCCESS)
    throw FileError(png.string(), "cannot encode the PNG");

  const std::filesystem::path svg = std::filesystem::path(stem).concat(".svg");
  std::string svg_bytes;
  {
    std::unique_ptr<cairo_surface_t, SurfaceDeleter> vector(cairo_svg_surface_create_for_stream(append, &svg_bytes, width, height));
    render(vector.get(), grown, width, height, svg);
    cairo_surface_finish(vector.get());
    if (cairo_surface_status(vector.get()) != CAIRO_STATUS_SUCCESS)
      throw FileError(svg.string(), std::string("cannot encode the SVG: ") + cairo_status_to_string(cairo_surface_status(vector.get())));
  }
  writeFileAtomically(png, png_bytes);
  writeFileAtomically(svg, svg_bytes);
}

}  // namespace hipnav::evaluation
