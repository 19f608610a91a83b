#include "colrio/odometry/turn_bias.hpp"

#include <cmath>
#include <stdexcept>

#include "colrio/geometry/so3.hpp"

namespace colrio::odometry {

Eigen::Matrix3d turn_bias_covariance(const Eigen::Matrix3d& world_R_body, const Eigen::Matrix3d& delta_R,
                                     double sigma) {
  if (!(sigma >= 0.0) || !std::isfinite(sigma))
    throw std::invalid_argument("turn bias covariance: sigma must be finite and >= 0");
  const Eigen::Vector3d up = world_R_body.transpose().col(2);  // world z in the body frame
  const double turn = std::fabs(geometry::so3_log(delta_R).dot(up));
  const double s = sigma * turn;
  return s * s * (Eigen::Matrix3d::Identity() - up * up.transpose());
}

}  // namespace colrio::odometry
