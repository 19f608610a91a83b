#pragma once
// A small dependency-free line-plot writer: panels of polylines with axes, ticks, grid, a legend and a
// title, stacked vertically in one plain-text SVG document. Used for trajectory top views, error over
// time and bandwidth over time in the mission reports.
#include <cstddef>
#include <string>
#include <vector>

namespace colrio::eval {

/// One polyline. Non-finite points break the line (a gap) instead of being drawn.
struct Series {
  std::string label;   ///< legend entry; empty keeps the series out of the legend
  std::vector<double> x;
  std::vector<double> y;
  std::string colour;  ///< any SVG colour; empty picks palette_colour(index of the series)
  bool dashed = false;
  double width = 1.5;  ///< stroke width in pixels
};

struct LinePlot {
  std::string title;
  std::string x_label;
  std::string y_label;
  std::vector<Series> series;
  bool equal_aspect = false;  ///< one unit is equally long on both axes (maps and top views)
  bool y_from_zero = false;   ///< the y axis includes 0 (errors, bandwidth)
};

struct SvgLayout {
  double width = 900.0;         ///< pixels, the whole document
  double panel_height = 480.0;  ///< pixels, each panel
};

/// Colour i of a ten-colour qualitative palette (matplotlib's tab10 values), cycling.
std::string palette_colour(std::size_t index);

/// The SVG document with one panel per plot, top to bottom. Throws std::invalid_argument when a
/// series has x and y of different lengths.
std::string render_svg(const std::vector<LinePlot>& panels, const SvgLayout& layout = {});

/// render_svg written to `path`; throws std::runtime_error naming the file when writing fails.
void write_svg(const std::string& path, const std::vector<LinePlot>& panels, const SvgLayout& layout = {});

}  // namespace colrio::eval
