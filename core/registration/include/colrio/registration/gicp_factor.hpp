#pragma once
// One GICP correspondence: source point a (covariance Ca) and target point b (covariance Cb)
// under the pose T = T_target_source. Residual r = b - T a, weighted by the combined covariance
// W = (Cb + R Ca R^T)^-1 (held fixed while linearising, as in Segal et al.).
// The pose is perturbed on the right, T <- T * Exp(delta), delta = (rotation, translation), so
// dr/d(rotation) = R [a]x and dr/d(translation) = -R.
#include <cstddef>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "colrio/geometry/so3.hpp"

namespace colrio::registration {

using Matrix36d = Eigen::Matrix<double, 3, 6>;

/// Normal equations accumulated over correspondences.
struct LinearSystem {
  geometry::Matrix6d H = geometry::Matrix6d::Zero();  ///< sum J^T W J
  geometry::Vector6d g = geometry::Vector6d::Zero();  ///< sum J^T W r
  double error = 0.0;                                 ///< sum r^T W r
  double squared_distance = 0.0;                      ///< sum |r|^2 (for the fitness)
  std::size_t inliers = 0;

  void add(const LinearSystem& o) {
    H += o.H;
    g += o.g;
    error += o.error;
    squared_distance += o.squared_distance;
    inliers += o.inliers;
  }
};

struct GicpFactor {
  static Eigen::Vector3d residual(const Eigen::Isometry3d& T, const Eigen::Vector3d& a,
                                  const Eigen::Vector3d& b) {
    return b - T * a;
  }

  static Matrix36d jacobian(const Eigen::Isometry3d& T, const Eigen::Vector3d& a) {
    Matrix36d J;
    J.leftCols<3>() = T.linear() * geometry::hat(a);
    J.rightCols<3>() = -T.linear();
    return J;
  }

  static Eigen::Matrix3d weight(const Eigen::Isometry3d& T, const Eigen::Matrix3d& Ca,
                                const Eigen::Matrix3d& Cb) {
    const Eigen::Matrix3d& R = T.linear();
    return (Cb + R * Ca * R.transpose()).inverse();
  }

  /// Mahalanobis error r^T W r.
  static double error(const Eigen::Isometry3d& T, const Eigen::Vector3d& a, const Eigen::Matrix3d& Ca,
                      const Eigen::Vector3d& b, const Eigen::Matrix3d& Cb) {
    const Eigen::Vector3d r = residual(T, a, b);
    return r.dot(weight(T, Ca, Cb) * r);
  }

  /// Adds this correspondence to `sys`, returns its error r^T W r. Worked in the source frame, which avoids forming J:
  /// with M = R^T W R = (Ca + R^T Cb R)^-1 and v = M R^T r,
  ///   J^T W J = [[a]x^T M [a]x, [a]x M], [M [a]x, M]],  J^T W r = [v x a, -v],  r^T W r = (R^T r).v
  static double linearize(const Eigen::Isometry3d& T, const Eigen::Vector3d& a, const Eigen::Matrix3d& Ca,
                          const Eigen::Vector3d& b, const Eigen::Matrix3d& Cb, LinearSystem& sys) {
    const Eigen::Matrix3d& R = T.linear();
    const Eigen::Vector3d r = residual(T, a, b);
    Eigen::Matrix3d C = Ca;
    C.noalias() += R.transpose() * Cb * R;
    const Eigen::Matrix3d M = C.inverse();
    const Eigen::Vector3d u = R.transpose() * r;
    const Eigen::Vector3d v = M * u;
    Eigen::Matrix3d N;  // [a]x M, column by column
    for (int j = 0; j < 3; ++j) N.col(j) = a.cross(M.col(j));
    Eigen::Matrix3d Hrr;  // [a]x^T M [a]x = [a]x N^T, column j = a x (row j of N)
    for (int j = 0; j < 3; ++j) Hrr.col(j) = a.cross(N.row(j).transpose());
    sys.H.topLeftCorner<3, 3>() += Hrr;
    sys.H.topRightCorner<3, 3>() += N;
    sys.H.bottomLeftCorner<3, 3>() += N.transpose();
    sys.H.bottomRightCorner<3, 3>() += M;
    sys.g.head<3>() += v.cross(a);
    sys.g.tail<3>() -= v;
    const double e = u.dot(v);
    sys.error += e;
    sys.squared_distance += r.squaredNorm();
    ++sys.inliers;
    return e;
  }
};

}  // namespace colrio::registration
