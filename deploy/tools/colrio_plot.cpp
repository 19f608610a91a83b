// colrio_plot: the project's one plotter on the command line. Renders panels of line series,
// described in a JSON file, to an SVG document with core/eval's svg_plot (axes with ticks, grid,
// units in the axis labels, a legend), so the mission reports (deploy/tools/bench_report.py) draw
// with the same code as colrio_eval --plot.
//
//   colrio_plot SPEC.json OUT.svg [--width PX] [--panel-height PX]
//
// SPEC: {"panels": [{"title": "...", "x_label": "time (s)", "y_label": "uplink (kB/s)",
//                    "y_from_zero": true, "equal_aspect": false,
//                    "series": [{"label": "robot 0", "x": [...], "y": [...], "dashed": false}]}]}
// A null in x or y breaks the line there (a gap: a restart, a stretch without data).
#include <cmath>
#include <fstream>
#include <iostream>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "colrio/eval/svg_plot.hpp"

namespace {

using nlohmann::json;

std::vector<double> numbers(const json& array, const std::string& where) {
  if (!array.is_array()) throw std::runtime_error(where + " must be an array of numbers");
  std::vector<double> out;
  out.reserve(array.size());
  for (std::size_t i = 0; i < array.size(); ++i) {
    const json& v = array[i];
    if (v.is_null()) out.push_back(std::numeric_limits<double>::quiet_NaN());
    else if (v.is_number()) out.push_back(v.get<double>());
    else throw std::runtime_error(where + "[" + std::to_string(i) + "] is " + v.type_name() + ", not a number or null");
  }
  return out;
}

template <class T>
T field(const json& object, const char* name, const T& fallback, const std::string& where) {
  const auto it = object.find(name);
  if (it == object.end()) return fallback;
  try {
    return it->get<T>();
  } catch (const json::exception&) {
    throw std::runtime_error(where + "." + name + " has the wrong type (" + it->type_name() + ")");
  }
}

std::vector<colrio::eval::LinePlot> panels_of(const json& spec) {
  if (!spec.is_object() || !spec.contains("panels") || !spec["panels"].is_array())
    throw std::runtime_error("the spec must be an object with an array \"panels\"");
  std::vector<colrio::eval::LinePlot> panels;
  for (std::size_t p = 0; p < spec["panels"].size(); ++p) {
    const json& in = spec["panels"][p];
    const std::string where = "panels[" + std::to_string(p) + "]";
    if (!in.is_object()) throw std::runtime_error(where + " is not an object");
    colrio::eval::LinePlot plot;
    plot.title = field<std::string>(in, "title", "", where);
    plot.x_label = field<std::string>(in, "x_label", "", where);
    plot.y_label = field<std::string>(in, "y_label", "", where);
    plot.y_from_zero = field<bool>(in, "y_from_zero", false, where);
    plot.equal_aspect = field<bool>(in, "equal_aspect", false, where);
    const json series = in.value("series", json::array());
    if (!series.is_array()) throw std::runtime_error(where + ".series is not an array");
    for (std::size_t s = 0; s < series.size(); ++s) {
      const std::string at = where + ".series[" + std::to_string(s) + "]";
      if (!series[s].is_object()) throw std::runtime_error(at + " is not an object");
      colrio::eval::Series line;
      line.label = field<std::string>(series[s], "label", "", at);
      line.dashed = field<bool>(series[s], "dashed", false, at);
      line.x = numbers(series[s].value("x", json::array()), at + ".x");
      line.y = numbers(series[s].value("y", json::array()), at + ".y");
      if (line.x.size() != line.y.size())
        throw std::runtime_error(at + " ('" + line.label + "') has " + std::to_string(line.x.size()) + " x values but " +
                                 std::to_string(line.y.size()) + " y values");
      plot.series.push_back(std::move(line));
    }
    panels.push_back(std::move(plot));
  }
  if (panels.empty()) throw std::runtime_error("the spec has no panels");
  return panels;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Renders panels of line series described in a JSON file to an SVG document"};
  std::string spec_path, out_path;
  colrio::eval::SvgLayout layout;
  app.add_option("spec", spec_path, "JSON description of the panels (see the header of colrio_plot.cpp)")->required();
  app.add_option("out", out_path, "SVG file to write")->required();
  app.add_option("--width", layout.width, "document width, pixels")->check(CLI::Range(200.0, 10000.0));
  app.add_option("--panel-height", layout.panel_height, "height of each panel, pixels")->check(CLI::Range(100.0, 10000.0));
  CLI11_PARSE(app, argc, argv);
  std::vector<colrio::eval::LinePlot> panels;
  try {
    std::ifstream in(spec_path);
    if (!in) throw std::runtime_error("cannot open for reading");
    json spec;
    try {
      spec = json::parse(in);
    } catch (const json::parse_error& e) {
      throw std::runtime_error(std::string("not valid JSON: ") + e.what());
    }
    panels = panels_of(spec);
  } catch (const std::exception& e) {
    std::cerr << "colrio_plot: " << spec_path << ": " << e.what() << "\n";
    return 1;
  }
  try {
    colrio::eval::write_svg(out_path, panels, layout);  // its message names the file
  } catch (const std::exception& e) {
    std::cerr << "colrio_plot: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
