#pragma once
// Deterministic synthetic keyframes: robot r drives a circle of radius 10 m centred 30 r metres
// along x in a shared world, one keyframe per metre. Poses are in the robot's own odometry frame
// (its first pose), clouds are points on a cylindrical wall around the robot, in the body frame.
#include <cstdint>
#include <vector>

#include <Eigen/Geometry>

#include <colrio/geometry/point_cloud.hpp>

#include "robot_config.hpp"

namespace colrio::robot {

struct GeneratedRange {
  std::uint16_t peer;
  float distance_m;
};

struct GeneratedKeyframe {
  std::uint32_t index;
  double stamp;
  Eigen::Isometry3d odom_T_body;
  Eigen::Isometry3d prev_T_body;
  geometry::PointCloud cloud;
  std::vector<GeneratedRange> ranges;  ///< to every peer, at the keyframe's time
};

class KeyframeGenerator {
 public:
  KeyframeGenerator(std::uint16_t robot_id, const GeneratorConfig& config);
  GeneratedKeyframe make(std::uint32_t index) const;

 private:
  Eigen::Isometry3d world_T_body(std::uint16_t robot, std::uint32_t index) const;
  std::uint16_t robot_id_;
  GeneratorConfig config_;
};

}  // namespace colrio::robot
