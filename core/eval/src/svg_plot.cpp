#include "colrio/eval/svg_plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace colrio::eval {

namespace {

constexpr double kMarginLeft = 75.0;
constexpr double kMarginTop = 36.0;
constexpr double kMarginBottom = 48.0;
constexpr double kMarginRight = 20.0;
constexpr double kFontSize = 12.0;
constexpr double kCharWidth = 0.6 * kFontSize;  // rough width of a glyph, to size the legend
constexpr double kLegendRow = 18.0;
constexpr double kLegendSample = 26.0;

std::string escape_xml(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string fixed(double value, int decimals) {
  if (std::abs(value) < 0.5 * std::pow(10.0, -decimals)) value = 0.0;  // no "-0.0" on an axis
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  return buffer;
}

/// Value range of a data axis.
struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();

  void add(double v) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  bool valid() const { return lo <= hi; }
  double span() const { return hi - lo; }
};

/// Widens empty or zero-width ranges so that every plot has a drawable extent.
Range drawable(Range r) {
  if (!r.valid()) return Range{0.0, 1.0};
  if (r.span() <= 1e-12 * std::max(1.0, std::abs(r.lo))) {
    const double pad = std::max(0.5, 0.05 * std::abs(r.lo));
    return Range{r.lo - pad, r.hi + pad};
  }
  return r;
}

/// A "nice" tick spacing (1, 2 or 5 times a power of ten) giving about `target` ticks over `span`.
double tick_step(double span, int target) {
  const double raw = span / target;
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  const double fraction = raw / power;
  const double nice = fraction < 1.5 ? 1.0 : fraction < 3.5 ? 2.0 : fraction < 7.5 ? 5.0 : 10.0;
  return nice * power;
}

int tick_decimals(double step) { return std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9))); }

/// Maps data coordinates to pixels of one panel's plotting rectangle.
struct Frame {
  double left, top, width, height;
  Range x, y;

  double px(double v) const { return left + (v - x.lo) / x.span() * width; }
  double py(double v) const { return top + height - (v - y.lo) / y.span() * height; }
};

void render_axes(std::ostringstream& svg, const Frame& f, const LinePlot& plot) {
  svg << "<g font-size=\"" << kFontSize << "\" fill=\"#333\">\n";
  const double x_step = tick_step(f.x.span(), std::max(2, static_cast<int>(f.width / 90.0)));
  const double y_step = tick_step(f.y.span(), std::max(2, static_cast<int>(f.height / 60.0)));
  for (double v = std::ceil(f.x.lo / x_step) * x_step; v <= f.x.hi + 1e-9 * x_step; v += x_step) {
    const double x = f.px(v);
    svg << "<line x1=\"" << fixed(x, 1) << "\" y1=\"" << fixed(f.top, 1) << "\" x2=\"" << fixed(x, 1)
        << "\" y2=\"" << fixed(f.top + f.height, 1) << "\" stroke=\"#e5e5e5\"/>\n";
    svg << "<text x=\"" << fixed(x, 1) << "\" y=\"" << fixed(f.top + f.height + 16, 1)
        << "\" text-anchor=\"middle\">" << fixed(v, tick_decimals(x_step)) << "</text>\n";
  }
  for (double v = std::ceil(f.y.lo / y_step) * y_step; v <= f.y.hi + 1e-9 * y_step; v += y_step) {
    const double y = f.py(v);
    svg << "<line x1=\"" << fixed(f.left, 1) << "\" y1=\"" << fixed(y, 1) << "\" x2=\"" << fixed(f.left + f.width, 1)
        << "\" y2=\"" << fixed(y, 1) << "\" stroke=\"#e5e5e5\"/>\n";
    svg << "<text x=\"" << fixed(f.left - 6, 1) << "\" y=\"" << fixed(y + 4, 1) << "\" text-anchor=\"end\">"
        << fixed(v, tick_decimals(y_step)) << "</text>\n";
  }
  svg << "<rect x=\"" << fixed(f.left, 1) << "\" y=\"" << fixed(f.top, 1) << "\" width=\"" << fixed(f.width, 1)
      << "\" height=\"" << fixed(f.height, 1) << "\" fill=\"none\" stroke=\"#333\"/>\n";
  svg << "<text x=\"" << fixed(f.left + f.width / 2, 1) << "\" y=\"" << fixed(f.top - 12, 1)
      << "\" text-anchor=\"middle\" font-size=\"" << kFontSize + 3 << "\" font-weight=\"bold\">"
      << escape_xml(plot.title) << "</text>\n";
  svg << "<text x=\"" << fixed(f.left + f.width / 2, 1) << "\" y=\"" << fixed(f.top + f.height + 36, 1)
      << "\" text-anchor=\"middle\">" << escape_xml(plot.x_label) << "</text>\n";
  const double label_x = f.left - 58;
  const double label_y = f.top + f.height / 2;
  svg << "<text x=\"" << fixed(label_x, 1) << "\" y=\"" << fixed(label_y, 1)
      << "\" text-anchor=\"middle\" transform=\"rotate(-90 "
      << fixed(label_x, 1) << ' ' << fixed(label_y, 1) << ")\">" << escape_xml(plot.y_label) << "</text>\n";
  svg << "</g>\n";
}

std::string stroke_attributes(const Series& s, std::size_t index) {
  std::ostringstream a;
  a << "fill=\"none\" stroke=\"" << escape_xml(s.colour.empty() ? palette_colour(index) : s.colour)
    << "\" stroke-width=\"" << fixed(s.width, 2) << "\" stroke-linejoin=\"round\"";
  if (s.dashed) a << " stroke-dasharray=\"6 4\"";
  return a.str();
}

void render_series(std::ostringstream& svg, const Frame& f, const Series& s, std::size_t index) {
  // Runs of finite points become polylines; points closer than half a pixel to the last one drawn
  // are skipped, which keeps long trajectories small without changing the picture.
  std::vector<std::pair<double, double>> run;
  auto flush = [&]() {
    if (run.size() == 1) {  // a lone point would be invisible as a polyline
      svg << "<circle cx=\"" << fixed(run[0].first, 1) << "\" cy=\"" << fixed(run[0].second, 1) << "\" r=\""
          << fixed(s.width, 2) << "\" fill=\"" << escape_xml(s.colour.empty() ? palette_colour(index) : s.colour)
          << "\"/>\n";
    } else if (run.size() > 1) {
      svg << "<polyline " << stroke_attributes(s, index) << " points=\"";
      for (std::size_t k = 0; k < run.size(); ++k) {
        if (k > 0) svg << ' ';
        svg << fixed(run[k].first, 1) << ',' << fixed(run[k].second, 1);
      }
      svg << "\"/>\n";
    }
    run.clear();
  };
  for (std::size_t k = 0; k < s.x.size(); ++k) {
    if (!std::isfinite(s.x[k]) || !std::isfinite(s.y[k])) {
      flush();
      continue;
    }
    const std::pair<double, double> p{f.px(s.x[k]), f.py(s.y[k])};
    const bool last_of_run = k + 1 == s.x.size() || !std::isfinite(s.x[k + 1]) || !std::isfinite(s.y[k + 1]);
    if (!run.empty() && !last_of_run && std::hypot(p.first - run.back().first, p.second - run.back().second) < 0.5) {
      continue;
    }
    run.push_back(p);
  }
  flush();
}

double legend_width(const LinePlot& plot) {
  std::size_t longest = 0;
  for (const Series& s : plot.series) longest = std::max(longest, s.label.size());
  return longest == 0 ? 0.0 : kLegendSample + 14.0 + kCharWidth * static_cast<double>(longest);
}

void render_legend(std::ostringstream& svg, const LinePlot& plot, double left, double top) {
  double y = top + 10.0;
  svg << "<g font-size=\"" << kFontSize << "\" fill=\"#333\">\n";
  for (std::size_t i = 0; i < plot.series.size(); ++i) {
    const Series& s = plot.series[i];
    if (s.label.empty()) continue;
    svg << "<line x1=\"" << fixed(left, 1) << "\" y1=\"" << fixed(y, 1) << "\" x2=\"" << fixed(left + kLegendSample, 1)
        << "\" y2=\"" << fixed(y, 1) << "\" " << stroke_attributes(s, i) << "/>\n";
    svg << "<text x=\"" << fixed(left + kLegendSample + 6, 1) << "\" y=\"" << fixed(y + 4, 1) << "\">"
        << escape_xml(s.label) << "</text>\n";
    y += kLegendRow;
  }
  svg << "</g>\n";
}

void render_panel(std::ostringstream& svg, const LinePlot& plot, std::size_t index, double legend,
                  const SvgLayout& layout) {
  const double top = layout.panel_height * static_cast<double>(index);
  Range x_range, y_range;
  for (const Series& s : plot.series) {
    if (s.x.size() != s.y.size()) {
      throw std::invalid_argument("plot '" + plot.title + "': series '" + s.label + "' has " +
                                  std::to_string(s.x.size()) + " x values but " + std::to_string(s.y.size()) +
                                  " y values");
    }
    for (std::size_t k = 0; k < s.x.size(); ++k) {
      if (std::isfinite(s.x[k]) && std::isfinite(s.y[k])) {
        x_range.add(s.x[k]);
        y_range.add(s.y[k]);
      }
    }
  }
  if (plot.y_from_zero && y_range.valid()) y_range.add(0.0);
  Frame f;
  f.left = kMarginLeft;
  f.top = top + kMarginTop;
  f.width = std::max(50.0, layout.width - kMarginLeft - kMarginRight - (legend > 0 ? legend + 12.0 : 0.0));
  f.height = std::max(50.0, layout.panel_height - kMarginTop - kMarginBottom);
  f.x = drawable(x_range);
  f.y = drawable(y_range);
  // A little air around the data so lines do not run along the frame.
  const double x_pad = 0.03 * f.x.span();
  const double y_pad = 0.05 * f.y.span();
  f.x = Range{f.x.lo - x_pad, f.x.hi + x_pad};
  f.y = Range{f.y.lo - y_pad, f.y.hi + y_pad};
  if (plot.equal_aspect) {  // grow the axis with fewer pixels per unit until both scales agree
    const double units_per_pixel = std::max(f.x.span() / f.width, f.y.span() / f.height);
    const double x_grow = 0.5 * (units_per_pixel * f.width - f.x.span());
    const double y_grow = 0.5 * (units_per_pixel * f.height - f.y.span());
    f.x = Range{f.x.lo - x_grow, f.x.hi + x_grow};
    f.y = Range{f.y.lo - y_grow, f.y.hi + y_grow};
  }
  render_axes(svg, f, plot);
  const std::size_t id = index;  // clip paths are named per panel within the document
  svg << "<clipPath id=\"plot" << id << "\"><rect x=\"" << fixed(f.left, 1) << "\" y=\"" << fixed(f.top, 1)
      << "\" width=\"" << fixed(f.width, 1) << "\" height=\"" << fixed(f.height, 1) << "\"/></clipPath>\n";
  svg << "<g clip-path=\"url(#plot" << id << ")\">\n";
  for (std::size_t i = 0; i < plot.series.size(); ++i) render_series(svg, f, plot.series[i], i);
  svg << "</g>\n";
  if (legend_width(plot) > 0) render_legend(svg, plot, f.left + f.width + 12.0, f.top);
}

}  // namespace

std::string palette_colour(std::size_t index) {
  static const char* const kPalette[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
                                         "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};
  return kPalette[index % (sizeof(kPalette) / sizeof(kPalette[0]))];
}

std::string render_svg(const std::vector<LinePlot>& panels, const SvgLayout& layout) {
  const double height = layout.panel_height * static_cast<double>(std::max<std::size_t>(1, panels.size()));
  std::ostringstream svg;
  svg << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << fixed(layout.width, 0) << "\" height=\""
      << fixed(height, 0) << "\" viewBox=\"0 0 " << fixed(layout.width, 0) << ' ' << fixed(height, 0)
      << "\" font-family=\"sans-serif\">\n";
  svg << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  // One legend width for the document, so that the panels' plotting areas line up.
  double legend = 0.0;
  for (const LinePlot& plot : panels) legend = std::max(legend, legend_width(plot));
  for (std::size_t p = 0; p < panels.size(); ++p) render_panel(svg, panels[p], p, legend, layout);
  svg << "</svg>\n";
  return svg.str();
}

void write_svg(const std::string& path, const std::vector<LinePlot>& panels, const SvgLayout& layout) {
  const std::string document = render_svg(panels, layout);
  std::ofstream out(path, std::ios::trunc);
  if (!out) throw std::runtime_error(path + ": cannot open for writing");
  out << document;
  out.close();
  if (!out) throw std::runtime_error(path + ": write failed");
}

}  // namespace colrio::eval
