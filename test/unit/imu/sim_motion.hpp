#pragma once
// Simulated motion for the IMU and odometry tests: trajectories with exact derivatives from
// core/sim, their true states and their (noise-free) IMU samples.
#include <cmath>
#include <vector>

#include "colrio/imu/imu_state.hpp"
#include "colrio/io/dataset.hpp"
#include "colrio/sim/imu.hpp"
#include "colrio/sim/trajectory.hpp"

namespace colrio::test {

inline sim::TerrainSpec hilly_terrain() {
  sim::TerrainSpec t;
  t.min = {-100, -100};
  t.max = {100, 100};
  t.slope = {0.01, -0.02};
  t.bumps = {{{10, 5}, 0.8, 8.0}, {{-5, 12}, -0.5, 6.0}};
  t.waves = {{0.1, 17.0, 0.4, 0.3}};
  return t;
}

inline sim::TrajectorySpec ground_path() {
  sim::TrajectorySpec s;
  s.kind = sim::VehicleKind::Ground;
  s.waypoints = {{0, 0, 0}, {8, 2, 0}, {14, 9, 0}, {10, 16, 0}, {2, 14, 0}, {-4, 6, 0}};
  s.speed = 1.6;
  s.rest_before = 1.0;
  s.ramp = 2.0;
  return s;
}

inline sim::TrajectorySpec aerial_path() {
  sim::TrajectorySpec s;
  s.kind = sim::VehicleKind::Aerial;
  s.waypoints = {{0, 0, 2}, {10, 3, 4}, {16, 12, 3}, {8, 20, 6}, {-2, 14, 3}};
  s.speed = 2.5;
  s.rest_before = 1.0;
  s.ramp = 2.0;
  return s;
}

inline imu::ImuState true_state(const sim::Trajectory& trajectory, double t) {
  const sim::MotionState m = trajectory.state(t);
  imu::ImuState s;
  s.t = t;
  s.R = m.orientation.toRotationMatrix();
  s.p = m.position;
  s.v = m.velocity;
  return s;
}

/// Samples at t0, t0 + 1/rate, ... up to and including t1 (to rounding).
inline std::vector<io::ImuSample> ideal_samples(const sim::Trajectory& trajectory, double t0, double t1,
                                                double rate, double gravity) {
  std::vector<io::ImuSample> out;
  const int n = static_cast<int>(std::lround((t1 - t0) * rate));
  for (int k = 0; k <= n; ++k) out.push_back(sim::ideal_imu(trajectory.state(t0 + k / rate), gravity));
  return out;
}

}  // namespace colrio::test
