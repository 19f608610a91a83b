#include "colrio/eval/evaluation_plot.hpp"
#include "colrio/eval/svg_plot.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

using namespace colrio::eval;

namespace {

std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + what.size())) ++n;
  return n;
}

LinePlot bandwidth_plot() {
  LinePlot plot;
  plot.title = "Uplink <robot_0 & robot_1>";
  plot.x_label = "time [s]";
  plot.y_label = "kB/s";
  for (int r = 0; r < 2; ++r) {
    Series s;
    s.label = "robot_" + std::to_string(r);
    for (int i = 0; i < 100; ++i) {
      s.x.push_back(i);
      s.y.push_back(10.0 * r + std::sin(0.1 * i));
    }
    plot.series.push_back(s);
  }
  return plot;
}

}  // namespace

TEST(SvgPlot, RendersAxesLegendAndOnePolylinePerSeries) {
  const std::string svg = render_svg({bandwidth_plot()});
  EXPECT_EQ(svg.rfind("<?xml", 0), 0u);
  EXPECT_NE(svg.find("<svg xmlns=\"http://www.w3.org/2000/svg\""), std::string::npos);
  EXPECT_EQ(svg.substr(svg.size() - 7), "</svg>\n");
  EXPECT_EQ(count(svg, "<polyline"), 2u);
  EXPECT_NE(svg.find("Uplink &lt;robot_0 &amp; robot_1&gt;"), std::string::npos);  // escaped title
  EXPECT_NE(svg.find(">robot_1</text>"), std::string::npos);                         // legend
  EXPECT_NE(svg.find(palette_colour(0)), std::string::npos);
  EXPECT_NE(svg.find(palette_colour(1)), std::string::npos);
  EXPECT_NE(svg.find(">kB/s</text>"), std::string::npos);
  EXPECT_GE(count(svg, "text-anchor=\"middle\">"), 4u);  // ticks on the x axis
  EXPECT_EQ(count(svg, "<g"), count(svg, "</g>"));
}

TEST(SvgPlot, NonFinitePointsBreakTheLine) {
  LinePlot plot;
  Series s;
  s.x = {0, 1, 2, 3, 4, 5};
  s.y = {0, 1, std::numeric_limits<double>::quiet_NaN(), 3, 4, 5};
  plot.series.push_back(s);
  const std::string svg = render_svg({plot});
  EXPECT_EQ(count(svg, "<polyline"), 2u);
  EXPECT_EQ(svg.find("nan"), std::string::npos);
}

TEST(SvgPlot, StacksPanelsAndHandlesDegenerateData) {
  LinePlot flat;
  Series point;
  point.x = {3.0};
  point.y = {3.0};
  flat.series.push_back(point);
  LinePlot empty;
  SvgLayout layout;
  layout.panel_height = 300;
  const std::string svg = render_svg({flat, empty, bandwidth_plot()}, layout);
  EXPECT_NE(svg.find("height=\"900\""), std::string::npos);
  EXPECT_EQ(count(svg, "<clipPath"), 3u);
  EXPECT_EQ(count(svg, "<circle"), 1u);  // a lone point is still visible
  EXPECT_EQ(svg.find("nan"), std::string::npos);
  EXPECT_EQ(svg.find("inf"), std::string::npos);
}

TEST(SvgPlot, DropsPointsThatLandOnTheSamePixel) {
  LinePlot plot;
  Series s;
  for (int i = 0; i <= 100000; ++i) {
    s.x.push_back(1e-5 * i);
    s.y.push_back(1e-5 * i);
  }
  plot.series.push_back(s);
  const std::string svg = render_svg({plot});
  EXPECT_LT(svg.size(), 40000u);
}

TEST(SvgPlot, MismatchedSeriesIsAnError) {
  LinePlot plot;
  Series s;
  s.x = {1, 2};
  s.y = {1};
  plot.series.push_back(s);
  EXPECT_THROW(render_svg({plot}), std::invalid_argument);
  EXPECT_THROW(write_svg("/nonexistent/dir/plot.svg", {bandwidth_plot()}), std::runtime_error);
}

TEST(SvgPlot, EvaluationPlotsHaveATopViewAndAnErrorPanel) {
  std::vector<RobotTrajectories> robots(2);
  for (int r = 0; r < 2; ++r) {
    robots[r].name = "robot_" + std::to_string(r);
    for (int i = 0; i < 50; ++i) {
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.translation() = Eigen::Vector3d(i, r * 5.0 + std::sin(0.3 * i), 0.1 * std::cos(0.2 * i));
      robots[r].gt.stamps.push_back(10.0 + i);
      robots[r].gt.poses.push_back(T);
      T.translation().y() += 0.01 * i;
      robots[r].est.stamps.push_back(10.0 + i);
      robots[r].est.poses.push_back(T);
    }
  }
  EvaluationOptions options;
  options.joint = true;
  const Evaluation evaluation = evaluate(robots, options);
  const std::vector<LinePlot> plots = evaluation_plots(robots, evaluation);
  ASSERT_EQ(plots.size(), 2u);
  EXPECT_TRUE(plots[0].equal_aspect);
  ASSERT_EQ(plots[0].series.size(), 4u);  // truth and estimate per robot
  EXPECT_EQ(plots[0].series[0].colour, plots[0].series[1].colour);
  EXPECT_NE(plots[0].series[0].colour, plots[0].series[2].colour);
  EXPECT_TRUE(plots[0].series[0].dashed);
  ASSERT_EQ(plots[1].series.size(), 2u);
  EXPECT_EQ(plots[1].x_label, "time [s]");
  EXPECT_EQ(plots[1].series[0].x.front(), 0.0);
  EXPECT_EQ(plots[1].series[0].y, evaluation.robots[0].ape_errors);
  EXPECT_EQ(count(render_svg(plots), "<polyline"), 6u);
}

TEST(SvgPlot, YFromZeroPutsZeroOnTheAxis) {
  LinePlot plot = bandwidth_plot();
  for (Series& s : plot.series) {
    for (double& x : s.x) x += 10.0;  // no zero on either axis
    for (double& y : s.y) y += 50.0;
  }
  EXPECT_EQ(render_svg({plot}).find(">0</text>"), std::string::npos);
  plot.y_from_zero = true;
  EXPECT_NE(render_svg({plot}).find(">0</text>"), std::string::npos);
}
