#include "colrio/geometry/so3.hpp"

#include <cmath>

#include <Eigen/SVD>

namespace colrio::geometry {

Eigen::Matrix3d nearest_rotation(const Eigen::Matrix3d& M) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0.0 ? -1.0 : 1.0;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

Eigen::Quaterniond so3_exp(const Eigen::Vector3d& phi) {
  const double theta2 = phi.squaredNorm();
  const double theta = std::sqrt(theta2);
  double real, imag;
  if (theta < 1e-5) {
    // cos(t/2) and sin(t/2)/t to fourth order.
    real = 1.0 - theta2 / 8.0 + theta2 * theta2 / 384.0;
    imag = 0.5 - theta2 / 48.0 + theta2 * theta2 / 3840.0;
  } else {
    real = std::cos(0.5 * theta);
    imag = std::sin(0.5 * theta) / theta;
  }
  return Eigen::Quaterniond(real, imag * phi.x(), imag * phi.y(), imag * phi.z());
}

Eigen::Vector3d so3_log(const Eigen::Quaterniond& q_in) {
  Eigen::Quaterniond q = q_in.normalized();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();  // the short way round: angle in [0, pi]
  const Eigen::Vector3d v = q.vec();
  const double s = v.norm();
  if (s < 1e-8) {
    // atan2(s, w) / s ~= 1/w - s^2 / (3 w^3)
    const double w = q.w();
    return (2.0 / w - 2.0 * s * s / (3.0 * w * w * w)) * v;
  }
  const double theta = 2.0 * std::atan2(s, q.w());
  return (theta / s) * v;
}

Eigen::Matrix3d so3_right_jacobian(const Eigen::Vector3d& phi) {
  const double theta2 = phi.squaredNorm();
  const Eigen::Matrix3d W = hat(phi);
  if (theta2 < 1e-10) return Eigen::Matrix3d::Identity() - 0.5 * W + W * W / 6.0;
  const double theta = std::sqrt(theta2);
  return Eigen::Matrix3d::Identity() - (1.0 - std::cos(theta)) / theta2 * W +
         (theta - std::sin(theta)) / (theta2 * theta) * W * W;
}

Eigen::Matrix3d so3_right_jacobian_inverse(const Eigen::Vector3d& phi) {
  const double theta2 = phi.squaredNorm();
  const Eigen::Matrix3d W = hat(phi);
  if (theta2 < 1e-10) return Eigen::Matrix3d::Identity() + 0.5 * W + W * W / 12.0;
  const double theta = std::sqrt(theta2);
  const double c = 1.0 / theta2 - (1.0 + std::cos(theta)) / (2.0 * theta * std::sin(theta));
  return Eigen::Matrix3d::Identity() + 0.5 * W + c * W * W;
}

namespace {
// Left Jacobian of SO(3): Jl(phi) = Jr(-phi).
Eigen::Matrix3d so3_left_jacobian(const Eigen::Vector3d& phi) { return so3_right_jacobian(-phi); }
Eigen::Matrix3d so3_left_jacobian_inverse(const Eigen::Vector3d& phi) {
  return so3_right_jacobian_inverse(-phi);
}
}  // namespace

Eigen::Isometry3d se3_exp(const Vector6d& xi) {
  const Eigen::Vector3d phi = xi.head<3>();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = so3_exp(phi).toRotationMatrix();
  T.translation() = so3_left_jacobian(phi) * xi.tail<3>();
  return T;
}

Vector6d se3_log(const Eigen::Isometry3d& T) {
  Vector6d xi;
  const Eigen::Vector3d phi = so3_log(Eigen::Matrix3d(T.linear()));
  xi.head<3>() = phi;
  xi.tail<3>() = so3_left_jacobian_inverse(phi) * T.translation();
  return xi;
}

}  // namespace colrio::geometry
