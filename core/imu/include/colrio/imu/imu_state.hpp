#pragma once
// The navigation state of the body (= IMU) frame in the world frame, with the IMU biases.
#include <Eigen/Core>

namespace colrio::imu {

struct ImuState {
  double t = 0.0;                                     ///< seconds, dataset clock
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();    ///< world_R_body
  Eigen::Vector3d p = Eigen::Vector3d::Zero();        ///< body origin in the world, metres
  Eigen::Vector3d v = Eigen::Vector3d::Zero();        ///< world-frame velocity, m/s
  Eigen::Vector3d bias_g = Eigen::Vector3d::Zero();   ///< gyro bias, rad/s
  Eigen::Vector3d bias_a = Eigen::Vector3d::Zero();   ///< accelerometer bias, m/s^2
};

/// World gravity vector for a z-up world: (0, 0, -magnitude).
inline Eigen::Vector3d gravity_vector(double magnitude) { return Eigen::Vector3d(0.0, 0.0, -magnitude); }

}  // namespace colrio::imu
