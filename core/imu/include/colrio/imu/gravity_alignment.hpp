#pragma once
// Initial attitude and gyro bias from IMU samples taken at rest. At rest the accelerometer reads
// R^T (0, 0, g): its mean direction gives roll and pitch (yaw is unobservable and set to 0), and
// the mean rate is the gyro bias (Earth rate, 7e-5 rad/s, is below the bias resolution of
// automotive-grade sensors and ignored). The accelerometer bias cannot be told apart from a tilt
// at rest; it is set to zero and left to the smoother.
#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "colrio/imu/imu_state.hpp"
#include "colrio/io/dataset.hpp"

namespace colrio::imu {

struct GravityAlignmentConfig {
  std::size_t min_samples = 100;    ///< 0.5 s at 200 Hz
  double max_accel_std = 0.2;       ///< m/s^2, per-axis spread allowed for "at rest"
  double max_gyro_std = 0.02;       ///< rad/s, per-axis spread allowed for "at rest"
  double max_gravity_error = 0.5;   ///< m/s^2, allowed |mean accel| - gravity (accel bias, scale)
  double gravity = 9.80;            ///< m/s^2
};

struct GravityAlignment {
  ImuState state;                   ///< t of the last sample, R with yaw 0, p = v = 0, bias_g set
  Eigen::Vector3d mean_accel = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_std = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_std = Eigen::Vector3d::Zero();
  std::size_t samples = 0;
};

/// Throws ImuError (from preintegration.hpp) naming the failed check: too few samples, a
/// non-finite sample, time not increasing, or motion (spread or magnitude outside the limits).
GravityAlignment align_gravity(const std::vector<io::ImuSample>& samples, const GravityAlignmentConfig& config = {});

/// Rotation world_R_body with zero yaw whose body frame sees `up_in_body` as world +z.
Eigen::Matrix3d attitude_from_gravity(const Eigen::Vector3d& up_in_body);

}  // namespace colrio::imu
