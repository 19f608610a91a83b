#include "colrio/sim/imu.hpp"

#include <cmath>
#include <stdexcept>

namespace colrio::sim {

io::ImuSample ideal_imu(const MotionState& s, double gravity) {
  io::ImuSample m;
  m.t = s.t;
  m.gyro = s.angular_velocity;
  m.accel = s.orientation.conjugate() * (s.acceleration + Eigen::Vector3d(0.0, 0.0, gravity));
  return m;
}

ImuSimulator::ImuSimulator(const io::ImuInfo& info, double gravity, Rng rng, std::optional<ImuAxisErrors> axis_errors)
    : info_(info), gravity_(gravity), rng_(rng), axis_errors_(axis_errors) {
  if (!(info.rate_hz > 0.0)) throw std::invalid_argument("imu: rate must be positive");
  for (int i = 0; i < 3; ++i) gyro_bias_[i] = rng_.normal(info.gyro_bias_initial_sigma);
  for (int i = 0; i < 3; ++i) accel_bias_[i] = rng_.normal(info.accel_bias_initial_sigma);
}

io::ImuSample ImuSimulator::measure(const MotionState& state) {
  io::ImuSample m = ideal_imu(state, gravity_);
  if (axis_errors_) {
    m.gyro = axis_errors_->gyro * m.gyro;
    m.accel = axis_errors_->accel * m.accel;
  }
  const double sqrt_rate = std::sqrt(info_.rate_hz), sqrt_dt = 1.0 / sqrt_rate;
  for (int i = 0; i < 3; ++i) m.gyro[i] += gyro_bias_[i] + rng_.normal(info_.gyro_noise_density * sqrt_rate);
  for (int i = 0; i < 3; ++i) m.accel[i] += accel_bias_[i] + rng_.normal(info_.accel_noise_density * sqrt_rate);
  for (int i = 0; i < 3; ++i) gyro_bias_[i] += rng_.normal(info_.gyro_bias_random_walk * sqrt_dt);
  for (int i = 0; i < 3; ++i) accel_bias_[i] += rng_.normal(info_.accel_bias_random_walk * sqrt_dt);
  return m;
}

}  // namespace colrio::sim
