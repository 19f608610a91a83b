// The colrio_plot command line (deploy/tools/colrio_plot.cpp), run as a separate process: the
// mission reports draw every plot through it. The tool's path comes from COLRIO_PLOT_TOOL
// (test/CMakeLists.txt); without it the test is skipped.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#ifdef COLRIO_PLOT_TOOL
#include "tool_run.hpp"
#endif

namespace fs = std::filesystem;

namespace {

#ifdef COLRIO_PLOT_TOOL

class PlotCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("colrio_plot_cli_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  colrio::test::ToolRun plot(const std::string& spec) {
    std::ofstream(dir_ / "spec.json") << spec;
    return colrio::test::run_tool(COLRIO_PLOT_TOOL, "'" + (dir_ / "spec.json").string() + "' '" +
                                                        (dir_ / "out.svg").string() + "'",
                                  dir_);
  }

  fs::path dir_;
};

TEST_F(PlotCli, PanelsHaveTicksUnitsAndALegend) {
  const auto r = plot(R"json({"panels": [
      {"title": "uplink per robot", "x_label": "server clock (s)", "y_label": "kB/s", "y_from_zero": true,
       "series": [{"label": "robot 0", "x": [0, 5, 10, 15], "y": [1.0, 2.0, null, 2.5]},
                  {"label": "robot 1", "x": [0, 5], "y": [3.0, 3.5], "dashed": true}]},
      {"title": "second", "series": []}]})json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string svg = colrio::test::slurp(dir_ / "out.svg");
  for (const char* text : {"uplink per robot", "server clock (s)", "kB/s", "robot 0", "robot 1", "second", "</svg>"})
    EXPECT_NE(svg.find(text), std::string::npos) << text;
  EXPECT_NE(svg.find(">10<"), std::string::npos) << "an x tick at 10";
  EXPECT_NE(svg.find("stroke-dasharray"), std::string::npos);
  // The null breaks robot 0's line: two runs, a polyline and a lone point.
  EXPECT_NE(svg.find("<circle"), std::string::npos);
}

TEST_F(PlotCli, BadSpecsNameTheProblem) {
  struct Case {
    const char* spec;
    const char* message;
  };
  for (const Case& c : {Case{"{\"panels\": [", "not valid JSON"},
                        Case{"{\"plots\": []}", "array \"panels\""},
                        Case{"{\"panels\": []}", "no panels"},
                        Case{R"({"panels": [{"series": [{"label": "a", "x": [1, 2], "y": [1]}]}]})",
                             "panels[0].series[0] ('a') has 2 x values but 1 y values"},
                        Case{R"({"panels": [{"series": [{"x": [1, "two"], "y": [1, 2]}]}]})",
                             "panels[0].series[0].x[1] is string"},
                        Case{R"({"panels": [{"title": 3}]})", "panels[0].title has the wrong type"}}) {
    const auto r = plot(c.spec);
    EXPECT_EQ(r.exit_code, 1) << c.spec;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << c.spec << ": " << r.err;
    EXPECT_NE(r.err.find("spec.json"), std::string::npos) << r.err;
  }
  const auto missing = colrio::test::run_tool(COLRIO_PLOT_TOOL, "/nonexistent/spec.json out.svg", dir_);
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("/nonexistent/spec.json: cannot open"), std::string::npos) << missing.err;
  std::ofstream(dir_ / "ok.json") << R"({"panels": [{"title": "t"}]})";
  const auto unwritable =
      colrio::test::run_tool(COLRIO_PLOT_TOOL, "'" + (dir_ / "ok.json").string() + "' /nonexistent/dir/out.svg", dir_);
  EXPECT_EQ(unwritable.exit_code, 1);
  EXPECT_NE(unwritable.err.find("/nonexistent/dir/out.svg"), std::string::npos) << unwritable.err;
}

#else

TEST(PlotCli, Skipped) { GTEST_SKIP() << "COLRIO_PLOT_TOOL is not defined: the CLI is not built with the tests"; }

#endif

}  // namespace
