// Smoke test of the colrio_eval command line, run as a separate process. The tool's path comes from
// COLRIO_EVAL_TOOL (test/CMakeLists.txt); without it the test is skipped.
#include "colrio/io/trajectory.hpp"

#include <gtest/gtest.h>
#ifdef COLRIO_EVAL_TOOL
#include <nlohmann/json.hpp>

#include "tool_run.hpp"
#endif

#include <cmath>
#include <filesystem>
#include <fstream>

#include <unistd.h>

namespace fs = std::filesystem;

namespace {

#ifdef COLRIO_EVAL_TOOL

using colrio::test::slurp;
using colrio::test::ToolRun;

class EvalCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("colrio_eval_cli_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "gt");
    fs::create_directories(dir_ / "est");
  }
  void TearDown() override { fs::remove_all(dir_); }

  ToolRun run(const std::string& arguments) { return colrio::test::run_tool(COLRIO_EVAL_TOOL, arguments, dir_); }

  /// A robot driving a wavy loop; the estimate is the truth shifted by `offset` (same for every pose).
  void write_robot(const std::string& name, double radius, const Eigen::Vector3d& offset, bool with_estimate) {
    colrio::io::Trajectory gt, est;
    for (int i = 0; i < 300; ++i) {
      const double a = 0.02 * i;
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.translation() = Eigen::Vector3d(radius * std::cos(a), radius * std::sin(a), 0.3 * std::sin(5 * a));
      gt.stamps.push_back(1000.0 + 0.1 * i);
      gt.poses.push_back(T);
      T.translation() += offset;
      est.stamps.push_back(1000.0 + 0.1 * i + 0.001);
      est.poses.push_back(T);
    }
    colrio::io::write_tum((dir_ / "gt" / (name + ".tum")).string(), gt);
    if (with_estimate) colrio::io::write_tum((dir_ / "est" / (name + ".tum")).string(), est);
  }

  fs::path dir_;
};

TEST_F(EvalCli, HelpExitsCleanly) {
  const ToolRun r = run("--help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("--joint"), std::string::npos);
}

TEST_F(EvalCli, KittiFilesReproduceEvo) {
  const std::string json = (dir_ / "kitti.json").string();
  const ToolRun r = run("--gt " COLRIO_SHARED_DATA "/trajectories/KITTI_00_gt.txt --est " COLRIO_SHARED_DATA
                    "/trajectories/KITTI_00_ORB.txt --align se3 --match index --json '" +
                    json + "' --plot '" + (dir_ / "kitti.svg").string() + "'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(slurp(json));
  EXPECT_NEAR(j["rmse"].get<double>(), 1.3034497145650266, 1e-9);
  EXPECT_NEAR(j["sse"].get<double>(), 7715.073440292808, 1e-9);
  EXPECT_NEAR(j["std"].get<double>(), 0.6002822693968323, 1e-9);
  EXPECT_EQ(j["robots"]["KITTI_00_ORB"]["matched"].get<int>(), 4541);
  EXPECT_NE(slurp(dir_ / "kitti.svg").find("</svg>"), std::string::npos);
}

TEST_F(EvalCli, DirectoriesWithJointAlignment) {
  // Two robots whose estimates are shifted differently: each is perfect alone, not together.
  write_robot("robot_0", 20.0, Eigen::Vector3d(1.0, 0.0, 0.0), true);
  write_robot("robot_1", 10.0, Eigen::Vector3d(-1.0, 0.0, 0.0), true);
  write_robot("robot_2", 15.0, Eigen::Vector3d::Zero(), false);  // truth for a robot that did not run
  const std::string args = "--gt '" + (dir_ / "gt").string() + "' --est '" + (dir_ / "est").string() + "'";

  const ToolRun separate = run(args + " --json -");
  ASSERT_EQ(separate.exit_code, 0) << separate.err;
  EXPECT_NE(separate.err.find("robot_2"), std::string::npos);  // reported, not fatal
  const nlohmann::json s = nlohmann::json::parse(separate.out);
  EXPECT_EQ(s["scope"], "per_robot_pooled");
  EXPECT_EQ(s["matching"], "time");
  EXPECT_LT(s["rmse"].get<double>(), 1e-9);
  EXPECT_EQ(s["missing_estimates"], nlohmann::json::array({"robot_2"}));

  const ToolRun joint = run(args + " --joint --json - --plot '" + (dir_ / "swarm.svg").string() + "'");
  ASSERT_EQ(joint.exit_code, 0) << joint.err;
  const nlohmann::json j = nlohmann::json::parse(joint.out);
  EXPECT_EQ(j["scope"], "joint");
  EXPECT_GT(j["rmse"].get<double>(), 0.5);
  EXPECT_EQ(j["count"].get<int>(), 600);
  ASSERT_TRUE(j["robots"].contains("robot_0"));
  ASSERT_TRUE(j["robots"].contains("robot_1"));
  EXPECT_LT(j["robots"]["robot_0"]["own_alignment"]["rmse"].get<double>(), 1e-9);
  EXPECT_GT(j["robots"]["robot_0"]["rmse"].get<double>(), 0.5);
  EXPECT_TRUE(j.contains("joint_alignment"));
  const std::string svg = slurp(dir_ / "swarm.svg");
  EXPECT_NE(svg.find("robot_1 estimate"), std::string::npos);
}

TEST_F(EvalCli, EstimateWithoutGroundTruthIsAnError) {
  write_robot("robot_0", 20.0, Eigen::Vector3d::Zero(), true);
  fs::copy_file(dir_ / "est" / "robot_0.tum", dir_ / "est" / "robot_3.tum");
  const ToolRun r = run("--gt '" + (dir_ / "gt").string() + "' --est '" + (dir_ / "est").string() + "'");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("robot_3.tum"), std::string::npos) << r.err;
}

TEST_F(EvalCli, MalformedFileNamesTheLine) {
  write_robot("robot_0", 20.0, Eigen::Vector3d::Zero(), true);
  {
    std::ofstream bad(dir_ / "est" / "robot_0.tum", std::ios::app);
    bad << "2000 1 2 3 0 0 0\n";
  }
  const ToolRun r = run("--gt '" + (dir_ / "gt").string() + "' --est '" + (dir_ / "est").string() + "'");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("robot_0.tum:301: expected 8 fields"), std::string::npos) << r.err;
}

TEST_F(EvalCli, BadArgumentsFail) {
  EXPECT_NE(run("--gt /nonexistent --est /nonexistent").exit_code, 0);
  EXPECT_NE(run("--gt a --est b --align affine").exit_code, 0);
  write_robot("robot_0", 20.0, Eigen::Vector3d::Zero(), true);
  const fs::path est_file = dir_ / "est" / "robot_0.tum";
  const ToolRun r = run("--gt '" + (dir_ / "gt").string() + "' --est '" + est_file.string() + "'");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("both be files or both be directories"), std::string::npos) << r.err;
}

#else

TEST(EvalCli, Skipped) { GTEST_SKIP() << "COLRIO_EVAL_TOOL is not defined: the CLI is not built with the tests"; }

#endif

}  // namespace
