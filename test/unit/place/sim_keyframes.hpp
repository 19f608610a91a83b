#pragma once
// Keyframes from the simulator for place-recognition tests and colrio_bench place: a robot's
// LiDAR frames over a time span, one keyframe each time the true body position has moved
// `spacing` metres, its cloud moved from the LiDAR frame into the body frame with the stated
// body_T_lidar (what a robot is told).
// Ground truth picks the keyframes (a test shortcut for the odometry's keyframe selection); the
// clouds are not deskewed (at 1.5 m/s a sweep moves the sensor 15 cm, far below a 4 m bin).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include <Eigen/Geometry>

#include "colrio/geometry/point_cloud.hpp"
#include "colrio/io/dataset.hpp"
#include "colrio/sim/simulator.hpp"

namespace colrio::place::testing {

struct SimKeyframe {
  std::uint32_t robot = 0;   ///< robot id
  std::uint32_t index = 0;   ///< keyframe index of that robot
  double stamp = 0.0;        ///< end of the sweep, when the keyframe exists
  Eigen::Isometry3d world_T_body = Eigen::Isometry3d::Identity();  ///< truth at mid-sweep
  geometry::PointCloud cloud;  ///< body frame
};

/// Moves a LiDAR-frame cloud into the body frame (xyz only; other channels are not needed here).
inline geometry::PointCloud to_body_frame(const geometry::PointCloud& lidar_cloud, const Eigen::Isometry3d& body_T_lidar) {
  geometry::PointCloud body;
  body.reserve(lidar_cloud.size(), false, false, false);
  const Eigen::Isometry3f transform = body_T_lidar.cast<float>();
  for (const Eigen::Vector3f& p : lidar_cloud.xyz) body.xyz.push_back(transform * p);
  return body;
}

/// Calls on_keyframe(SimKeyframe&&) for the keyframes of robot index `robot` in [t_begin, t_end)
/// (clouds are large: a caller that keeps only descriptors never holds them all).
template <class OnKeyframe>
void for_each_keyframe(const sim::Simulation& sim, std::size_t robot, double t_begin, double t_end, double spacing,
                       OnKeyframe&& on_keyframe, std::uint64_t seed = 1) {
  io::LidarFrame frame;
  const double period = sim.lidar(robot).period();
  const auto& spec = sim.scenario().robots[robot];
  std::uint32_t index = 0;
  Eigen::Vector3d last = Eigen::Vector3d::Constant(1e300);
  for (auto k = static_cast<std::uint64_t>(std::ceil(t_begin / period)); (k + 1) * period <= t_end; ++k) {
    const double mid = (k + 0.5) * period;
    const sim::MotionState state = sim.trajectory(robot).state(mid);
    if ((state.position - last).norm() < spacing) continue;
    last = state.position;
    sim.render_frame(robot, k, seed, frame);
    SimKeyframe kf;
    kf.robot = spec.id;
    kf.index = index++;
    kf.stamp = (k + 1) * period;
    kf.world_T_body.linear() = state.orientation.toRotationMatrix();
    kf.world_T_body.translation() = state.position;
    kf.cloud = to_body_frame(frame.cloud, spec.stated_body_T_lidar);  // what the robot is told
    on_keyframe(std::move(kf));
  }
}

/// Orders keyframes (anything with .stamp and .robot) by stamp, the order a server receives
/// them, robot id breaking ties.
template <class Keyframe>
void sort_by_arrival(std::vector<Keyframe>& keyframes) {
  std::stable_sort(keyframes.begin(), keyframes.end(), [](const Keyframe& a, const Keyframe& b) {
    return a.stamp != b.stamp ? a.stamp < b.stamp : a.robot < b.robot;
  });
}

}  // namespace colrio::place::testing
