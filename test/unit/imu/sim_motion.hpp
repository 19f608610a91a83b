#pragma once
// Simulated motion for the IMU and odometry tests: trajectories with exact derivatives from
// core/sim, their true states and their (noise-free) IMU samples.
#include <cmath>
#include <vector>

#include "colrio/imu/imu_state.hpp"
#include "colrio/io/dataset.hpp"
#include "colrio/sim/imu.hpp"
#include "colrio/sim/trajectory.hpp"

#include "../sim/test_paths.hpp"

namespace colrio::test {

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
