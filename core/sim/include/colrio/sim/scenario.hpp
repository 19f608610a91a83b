#pragma once
// A scenario file (deploy/scenarios/*.yaml, documented in docs/DATASET.md) resolved into
// everything the simulator needs: terrain, solid primitives (macros such as trees, tunnels and
// scattered objects already expanded with the world seed), robots with trajectories and sensors.
// Loading checks every key: a malformed file gives a ScenarioError naming the file, the line, the
// key and the problem, and a robot path that runs into an obstacle is rejected.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "colrio/sim/imu.hpp"
#include "colrio/sim/lidar.hpp"
#include "colrio/sim/movers.hpp"
#include "colrio/sim/realism.hpp"
#include "colrio/sim/terrain.hpp"
#include "colrio/sim/trajectory.hpp"
#include "colrio/sim/uwb.hpp"
#include "colrio/sim/world.hpp"

namespace colrio::sim {

class ScenarioError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct RobotSpec {
  std::uint32_t id = 0;
  std::string name;
  TrajectorySpec trajectory;
  Eigen::Isometry3d body_T_lidar = Eigen::Isometry3d::Identity();  ///< the true one: the LiDAR renders with it
  /// What the dataset states (body_T_lidar but for Realism::extrinsic_error_m / _deg).
  Eigen::Isometry3d stated_body_T_lidar = Eigen::Isometry3d::Identity();
  Eigen::Vector3d antenna = Eigen::Vector3d::Zero();  ///< UWB antenna, body frame
  LidarConfig lidar;
  io::ImuInfo imu;
  std::optional<ImuAxisErrors> imu_axis_errors;  ///< Realism::imu_scale_error / _misalignment_deg
};

struct Scenario {
  std::string name;
  std::filesystem::path file;
  std::uint64_t seed = 1;        ///< default noise seed (--seed overrides)
  std::uint64_t world_seed = 1;  ///< places scattered objects; never changed by --seed
  double gravity = 9.80;
  double duration = 0.0;  ///< s; 0 = until every robot has stopped
  TerrainSpec terrain;
  std::vector<Primitive> primitives;
  std::vector<RobotSpec> robots;
  UwbConfig uwb;
  Realism realism;
  std::vector<MoverSpec> movers;    ///< placed with the world seed from realism.movers
  std::size_t movers_wanted = 0;    ///< what the densities asked for (a crowded world fits fewer)
};

/// Parses and validates a scenario file. Throws ScenarioError. `realism`, when given, replaces
/// the file's `realism` key (a preset name: "hard" or "none").
Scenario load_scenario(const std::filesystem::path& path, const std::optional<std::string>& realism = {});
/// Same, from YAML text; `name` stands in for the file name in messages.
Scenario parse_scenario(const std::string& yaml, const std::string& name);

}  // namespace colrio::sim
