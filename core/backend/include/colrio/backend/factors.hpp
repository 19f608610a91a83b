#pragma once
// Pose-graph factors as small value types: each holds its measurement and information and
// evaluates its error with analytic Jacobians. Conventions (see ../shared/data/README.md):
// - a pose X is an Eigen::Isometry3d world_T_body;
// - a pose is perturbed as X (+) d = (R Exp(d_rot), t + d_trans), with the tangent d ordered
//   (rotation, translation) like colrio::geometry; Jacobians are with respect to d;
// - the between error is e = [Log(R_err); t_err] with (R_err, t_err) = Z^-1 X_i^-1 X_j, and
//   chi2 = 1/2 e' Omega e, Omega in (rotation, translation) order.
#include <cstdint>
#include <optional>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "colrio/geometry/so3.hpp"

namespace colrio::backend {

using geometry::Matrix6d;
using geometry::Vector6d;

/// A pose variable's name. Multi-robot callers pack (robot, keyframe) into it as they like.
using Key = std::uint64_t;

/// X (+) d with d = (rotation, translation): right perturbation of the rotation, additive translation.
Eigen::Isometry3d retract(const Eigen::Isometry3d& X, const Vector6d& d);

/// Relative pose measurement Z = from_T_to.
struct BetweenFactor {
  Key from = 0;
  Key to = 0;
  Eigen::Isometry3d measured = Eigen::Isometry3d::Identity();
  Matrix6d information = Matrix6d::Identity();

  /// e = [Log(R_err); t_err]; the Jacobians, if asked for, are d e / d(tangent of X_from / X_to).
  Vector6d error(const Eigen::Isometry3d& X_from, const Eigen::Isometry3d& X_to, Matrix6d* J_from = nullptr,
                 Matrix6d* J_to = nullptr) const;
  /// Squared Mahalanobis distance e' Omega e (twice the chi2 contribution).
  double squared_mahalanobis(const Eigen::Isometry3d& X_from, const Eigen::Isometry3d& X_to) const {
    const Vector6d e = error(X_from, X_to);
    return e.dot(information * e);
  }
};

/// Absolute pose measurement P: e = [Log(R_p^T R); R_p^T (t - t_p)], i.e. the error of P^-1 X.
struct PriorFactor {
  Key key = 0;
  Eigen::Isometry3d measured = Eigen::Isometry3d::Identity();
  Matrix6d information = Matrix6d::Identity();

  Vector6d error(const Eigen::Isometry3d& X, Matrix6d* J = nullptr) const;
  double squared_mahalanobis(const Eigen::Isometry3d& X) const {
    const Vector6d e = error(X);
    return e.dot(information * e);
  }
};

/// Distance between two points fixed on two bodies (antenna lever arms in body frames), as a radio
/// measures it: e = |X_to * arm_to - X_from * arm_from| + b - range, with variance in m^2. b is the
/// pair's constant ranging bias (antenna delays, the same for every range of the pair): a scalar
/// variable of the graph when `bias` names one, else zero. de/db = 1.
struct RangeFactor {
  Key from = 0;
  Key to = 0;
  double range = 0.0;
  double variance = 1.0;
  Eigen::Vector3d arm_from = Eigen::Vector3d::Zero();
  Eigen::Vector3d arm_to = Eigen::Vector3d::Zero();
  std::optional<Key> bias;  ///< scalar variable, see PoseGraph::insert_scalar

  double error(const Eigen::Isometry3d& X_from, const Eigen::Isometry3d& X_to, double b = 0.0,
               Eigen::Matrix<double, 1, 6>* J_from = nullptr, Eigen::Matrix<double, 1, 6>* J_to = nullptr) const;
  double squared_mahalanobis(const Eigen::Isometry3d& X_from, const Eigen::Isometry3d& X_to, double b = 0.0) const {
    const double e = error(X_from, X_to, b);
    return e * e / variance;
  }
};

/// Gaussian prior on a scalar variable x: e = x - mean, with variance. A range bias gets one from
/// the radio's specified accuracy, which is what keeps it apart from the geometry.
struct ScalarPriorFactor {
  Key key = 0;
  double mean = 0.0;
  double variance = 1.0;

  double error(double x) const { return x - mean; }
  double squared_mahalanobis(double x) const { return error(x) * error(x) / variance; }
};

}  // namespace colrio::backend
