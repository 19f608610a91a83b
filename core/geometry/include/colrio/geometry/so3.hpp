#pragma once
// SO(3) and SE(3) maps used across the front-end and back-end. Conventions:
// - rotation vectors are axis * angle, in radians;
// - right Jacobian Jr(phi) satisfies Exp(phi + d) ~= Exp(phi) * Exp(Jr(phi) d) (Forster et al.);
// - an SE(3) tangent vector is ordered (rotation, translation), matching the 6x6 covariances in
//   the Keyframe message and the g2o information blocks after reordering.
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace colrio::geometry {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

/// Skew-symmetric matrix with hat(a) * b == a.cross(b).
inline Eigen::Matrix3d hat(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

/// Exponential map from a rotation vector to a unit quaternion (Taylor series near zero).
Eigen::Quaterniond so3_exp(const Eigen::Vector3d& phi);

/// Logarithm of a unit quaternion as a rotation vector with angle in [0, pi].
Eigen::Vector3d so3_log(const Eigen::Quaterniond& q);
inline Eigen::Vector3d so3_log(const Eigen::Matrix3d& R) { return so3_log(Eigen::Quaterniond(R)); }

/// Right Jacobian of SO(3) and its inverse.
Eigen::Matrix3d so3_right_jacobian(const Eigen::Vector3d& phi);
/// The rotation nearest to M in the Frobenius norm (through its SVD, with the sign that keeps
/// the determinant +1): the chordal mean of rotations when M is their sum.
Eigen::Matrix3d nearest_rotation(const Eigen::Matrix3d& M);
Eigen::Matrix3d so3_right_jacobian_inverse(const Eigen::Vector3d& phi);

/// SE(3) exponential: the translation part uses the left Jacobian, so se3_log(se3_exp(xi)) == xi.
Eigen::Isometry3d se3_exp(const Vector6d& xi);
Vector6d se3_log(const Eigen::Isometry3d& T);

/// A rigid transform built from a rotation vector and a translation: the simple "(R, t)" tangent
/// used by pose-graph residuals (rotation error as a rotation vector, translation error as is).
inline Eigen::Isometry3d make_pose(const Eigen::Quaterniond& q, const Eigen::Vector3d& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q.normalized().toRotationMatrix();
  T.translation() = t;
  return T;
}

}  // namespace colrio::geometry
