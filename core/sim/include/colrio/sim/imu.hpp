#pragma once
// IMU model: the ideal specific force and angular rate of a MotionState, optionally through
// scale-factor and axis-misalignment errors, plus white noise, a turn-on bias and a bias random
// walk (continuous-time densities, discretised at the sample rate).
#include <optional>

#include <Eigen/Core>

#include "colrio/io/dataset.hpp"
#include "colrio/sim/random.hpp"
#include "colrio/sim/trajectory.hpp"

namespace colrio::sim {

/// Noise-free measurement: body angular rate and R^T (a - g_world), g_world = (0, 0, -gravity).
io::ImuSample ideal_imu(const MotionState& state, double gravity);

/// What each triad measures of the true vector: I + diag(scale errors) + misalignment terms.
struct ImuAxisErrors {
  Eigen::Matrix3d gyro = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d accel = Eigen::Matrix3d::Identity();
};

class ImuSimulator {
 public:
  /// Draws the turn-on biases from `rng`, which then drives the noise.
  ImuSimulator(const io::ImuInfo& info, double gravity, Rng rng, std::optional<ImuAxisErrors> axis_errors = {});

  /// The measurement at state.t; advances the bias random walk by one sample period.
  io::ImuSample measure(const MotionState& state);
  const Eigen::Vector3d& gyro_bias() const { return gyro_bias_; }
  const Eigen::Vector3d& accel_bias() const { return accel_bias_; }

 private:
  io::ImuInfo info_;
  double gravity_;
  Rng rng_;
  std::optional<ImuAxisErrors> axis_errors_;
  Eigen::Vector3d gyro_bias_, accel_bias_;
};

}  // namespace colrio::sim
