// Malformed scenario files are rejected with the file, the line, the key and the problem.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "colrio/sim/scenario.hpp"

using namespace colrio::sim;

namespace {

const char* kValid = R"(name: tiny
seed: 4
world:
  ground: {extent: [-50, -50, 50, 50]}
  objects:
    - {type: building, name: block, position: [20, 0], size: [10, 10, 6]}
    - {type: ring, position: [0, 20, 3], major_radius: 2, minor_radius: 0.2}
robots:
  - {id: 0, kind: ground, waypoints: [[0, 0], [10, 5], [0, 10]]}
  - {id: 1, kind: aerial, waypoints: [[-10, 0, 2], [-10, 10, 3]]}
)";

std::string replace(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return text.replace(at, from.size(), to);
}

// The message of the ScenarioError thrown for `text`, or "" if it loads.
std::string error_of(const std::string& text) {
  try {
    parse_scenario(text, "bad.yaml");
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(Scenario, ValidFileLoads) {
  const Scenario s = parse_scenario(kValid, "tiny.yaml");
  EXPECT_EQ(s.name, "tiny");
  EXPECT_EQ(s.seed, 4u);
  ASSERT_EQ(s.robots.size(), 2u);
  EXPECT_EQ(s.robots[1].trajectory.kind, VehicleKind::Aerial);
  EXPECT_EQ(s.primitives.size(), 2u);
  EXPECT_EQ(s.primitives[0].name, "block");
  EXPECT_EQ(s.primitives[1].shape, Shape::Torus);
  EXPECT_EQ(s.robots[0].lidar.info.rings, 16);  // VLP-16 unless configured
  EXPECT_DOUBLE_EQ(s.robots[0].imu.rate_hz, 200.0);
  EXPECT_TRUE(s.uwb.signal_reported);
  const Scenario silent =
      parse_scenario(replace(kValid, "seed: 4", "seed: 4\nsensors: {uwb: {signal_reported: false, rssi_at_1m_dbm: -64}}"),
                     "silent.yaml");
  EXPECT_FALSE(silent.uwb.signal_reported);
  EXPECT_DOUBLE_EQ(silent.uwb.rssi_at_1m_dbm, -64.0);
}

TEST(Scenario, ErrorsNameFileLineKeyAndProblem) {
  struct Case {
    std::string text, expect;
  };
  const std::vector<Case> cases = {
      {replace(kValid, "size: [10, 10, 6]", "size: [10, 10, 6], raduis: 3"), "bad.yaml:6: world.objects[0].raduis: unknown key"},
      {replace(kValid, "major_radius: 2", "major_radius: -2"), "world.objects[1].major_radius: must be positive, got -2"},
      {replace(kValid, "minor_radius: 0.2", "minor_radius: thick"), "world.objects[1].minor_radius: expected a number, got 'thick'"},
      {replace(kValid, "extent: [-50, -50, 50, 50]", "extent: [-50, -50, 50]"), "world.ground.extent: expected a list of 4 numbers"},
      {replace(kValid, "type: building", "type: castle"), "world.objects[0].type: unknown object type 'castle'"},
      {replace(kValid, "kind: ground", "kind: boat"), "robots[0].kind: expected 'ground' or 'aerial'"},
      {replace(kValid, "[[0, 0], [10, 5], [0, 10]]", "[[0, 0]]"), "robots[0].waypoints: expected a list of at least two"},
      {replace(kValid, "[[0, 0], [10, 5], [0, 10]]", "[[0, 0], [80, 0]]"), "robots[0].waypoints[1]: waypoint lies outside the ground"},
      {replace(kValid, "[[0, 0], [10, 5], [0, 10]]", "[[0, 0], [30, 0]]"), "robot 'robot_0' runs into 'block'"},
      {replace(kValid, "id: 1", "id: 0"), "robots[1].id: duplicate robot id 0"},
      {replace(kValid, "name: tiny\n", ""), "(top level): missing required key 'name'"},
      {replace(kValid, "seed: 4", "seed: 4\nsensors: {lidar: {dropout: 1.5}}"), "sensors.lidar.dropout: must be in [0, 1], got 1.5"},
      {replace(kValid, "world:", "world: [\n"), "bad.yaml:"},
      {replace(kValid, "seed: 4", "seed: 4\nsensors: {uwb: {signal_reported: maybe}}"),
       "sensors.uwb.signal_reported: expected true or false, got 'maybe'"},
      {replace(kValid, "seed: 4", "seed: 4\nsensors: {uwb: {los_quality: 0.85}}"), "sensors.uwb.los_quality: unknown key"},
  };
  for (const auto& c : cases) {
    const std::string message = error_of(c.text);
    EXPECT_NE(message.find(c.expect), std::string::npos) << "expected '" << c.expect << "' in '" << message << "'";
    EXPECT_EQ(message.rfind("bad.yaml", 0), 0u) << message;
  }
}

TEST(Scenario, MissingFileIsNamed) {
  try {
    load_scenario("/nonexistent/scenario.yaml");
    FAIL();
  } catch (const ScenarioError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/scenario.yaml"), std::string::npos);
  }
}

TEST(Scenario, ShippedScenariosLoad) {
  for (const char* name : {"ugv3_campus", "uav10_rings", "tunnel3", "archway3", "ugv1_campus_patrol", "park4"}) {
    const std::string path = std::string(COLRIO_SOURCE_DIR) + "/deploy/scenarios/" + name + ".yaml";
    if (!std::ifstream(path)) {
      ADD_FAILURE() << path << " missing";
      continue;
    }
    EXPECT_NO_THROW(load_scenario(path)) << name;
  }
}

namespace colrio::sim {
namespace {

std::filesystem::path write_file(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path) << text;
  return path;
}

// `base` takes every top-level key a scenario lacks from another file; `laps` drives a route again.
TEST(Scenario, ABaseGivesTheWorldAndLapsDriveTheRouteAgain) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("colrio_scenario_base_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string world = R"(name: base
gravity: 9.7
world:
  ground: {extent: [-50, -50, 50, 50]}
robots:
  - {id: 0, waypoints: [[0, 0], [10, 0]]}
)";
  write_file(dir / "base.yaml", world);
  const Scenario once = load_scenario(write_file(dir / "once.yaml", R"(base: base.yaml
name: once
robots:
  - {id: 3, speed: 1.0, waypoints: [[0, 0], [10, 0], [10, 10], [0, 10], [0, 1]]}
)"));
  const Scenario four = load_scenario(write_file(dir / "four.yaml", R"(base: base.yaml
name: four
robots:
  - {id: 3, speed: 1.0, laps: 4, waypoints: [[0, 0], [10, 0], [10, 10], [0, 10], [0, 1]]}
)"));
  EXPECT_EQ(once.name, "once");
  EXPECT_DOUBLE_EQ(once.gravity, 9.7);  // from the base
  ASSERT_EQ(once.robots.size(), 1u);   // its own robots, not the base's
  EXPECT_EQ(once.robots[0].id, 3u);
  EXPECT_EQ(once.robots[0].trajectory.waypoints.size(), 5u);
  EXPECT_EQ(four.robots[0].trajectory.waypoints.size(), 5u + 3u * 4u);  // three more laps of the route after the start
  EXPECT_TRUE(four.robots[0].trajectory.waypoints.back().isApprox(once.robots[0].trajectory.waypoints.back()));

  write_file(dir / "self.yaml", "base: self.yaml\nname: self\n");
  EXPECT_THROW(load_scenario(dir / "self.yaml"), ScenarioError);  // a cycle ends, named
  write_file(dir / "missing.yaml", "base: nowhere.yaml\nname: m\n");
  try {
    load_scenario(dir / "missing.yaml");
    ADD_FAILURE() << "a missing base loaded";
  } catch (const ScenarioError& e) {
    EXPECT_NE(std::string(e.what()).find("nowhere.yaml"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace colrio::sim
