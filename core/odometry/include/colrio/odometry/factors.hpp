#pragma once
// The smoother's factors as small value types. Each one has
//   Eigen::VectorXd evaluate(const std::vector<const imu::ImuState*>& x,
//                            std::vector<Eigen::MatrixXd>* jacobians) const;
// returning the whitened residual (the cost is 1/2 |r|^2) and, if asked, one Jacobian per state
// with respect to the state's 15-dim tangent (keyframe_state.hpp). No solver types appear here:
// the Ceres adapter lives in solver.cpp.
//
// Pose measurements (LiDAR, server corrections) compare rigid transforms in the (rotation,
// translation) tangent of the measurement's own frame:
//   r = (Log(R_m^T R), R_m^T (t - t_m)),
// which is the body-frame perturbation T_m * (Exp(d_rot), d_t) of a scan-to-map registration, so
// a registration Hessian in that order is the information matrix as is.
//
// A registration of the LiDAR cloud measures world_T_lidar: convert with to_body(body_T_lidar).
// Degenerate geometry: pass the registration Hessian with PoseMeasurement::from_information(H)
// (a direction with zero eigenvalue gets zero weight), or a covariance with huge variances in the
// poorly constrained directions with from_covariance(C) (variances above 1e12 get zero weight).
// Either way the IMU factors carry those directions.
//
// moved(shift): the same factor for states seen from a frame moved by `shift` (new_T_old, a
// rotation about gravity and a translation; FactorGraph::move_frame), so that a server's
// correction can move the smoother's window without changing any residual.
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "colrio/geometry/so3.hpp"
#include "colrio/imu/imu_state.hpp"
#include "colrio/imu/preintegration.hpp"
#include "colrio/odometry/keyframe_state.hpp"

namespace colrio::odometry {

using StateRefs = std::vector<const imu::ImuState*>;
using Jacobians = std::vector<Eigen::MatrixXd>;

/// IMU preintegration between keyframes i and j (Forster et al., eq. 45): residual
/// (r_R, r_v, r_p, r_bg, r_ba), whitened with the preintegrated 9x9 covariance and the bias
/// random walk over the interval. The keyframe times must be the preintegration's start and end.
struct ImuFactor {
  static constexpr int kDim = 15;
  imu::ImuPreintegrator preintegration;
  Matrix15d sqrt_information;

  /// Throws std::invalid_argument if the preintegration holds no interval, or if
  /// `extra_accel_bias_covariance` (added to the accelerometer bias random walk over the
  /// interval, (m/s^2)^2, body frame) is not symmetric positive semi-definite.
  explicit ImuFactor(const imu::ImuPreintegrator& preintegration,
                     const Eigen::Matrix3d& extra_accel_bias_covariance = Eigen::Matrix3d::Zero());
  int dimension() const { return kDim; }
  Eigen::VectorXd evaluate(const StateRefs& x, Jacobians* jacobians) const;
  /// Unchanged: its residuals see R_i^T (p_j - p_i), R_i^T R_j and gravity, all invariant to a
  /// rotation about gravity and a translation.
  ImuFactor moved(const Eigen::Isometry3d&) const { return *this; }
};

/// A rigid-transform measurement with its square-root information (6x6, rotation first).
struct PoseMeasurement {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  geometry::Matrix6d sqrt_information = geometry::Matrix6d::Identity();

  static PoseMeasurement from_covariance(const Eigen::Isometry3d& pose, const geometry::Matrix6d& covariance);
  static PoseMeasurement from_information(const Eigen::Isometry3d& pose, const geometry::Matrix6d& information);

  /// The same measurement expressed for a frame rigidly attached to the measured one: from a
  /// measurement of world_T_lidar (scan-to-map registration of the LiDAR cloud) to one of
  /// world_T_body = world_T_lidar * body_T_lidar^-1. The right perturbations are related by the
  /// adjoint, d_body = Ad(body_T_lidar) d_lidar, so the square-root information becomes
  /// L Ad(body_T_lidar)^-1.
  PoseMeasurement to_body(const Eigen::Isometry3d& body_T_lidar) const;

  /// The same measurement seen from the frame `world_T_anchor`: of anchor_T_measured, for a
  /// RelativePoseFactor from the anchor's state. Its residual at the anchor is this one's (both
  /// live in the measured frame's tangent), so the information is unchanged.
  PoseMeasurement relative_to(const Eigen::Isometry3d& world_T_anchor) const {
    return {world_T_anchor.inverse() * pose, sqrt_information};
  }
};

/// Absolute pose of one keyframe: scan-to-map registration, or a correction from the server.
struct PoseFactor {
  static constexpr int kDim = 6;
  PoseMeasurement measurement;  ///< world_T_body
  int dimension() const { return kDim; }
  Eigen::VectorXd evaluate(const StateRefs& x, Jacobians* jacobians) const;
  /// The measured pose moves; its residual lives in the measured frame, so the information stays.
  PoseFactor moved(const Eigen::Isometry3d& shift) const { return {{shift * measurement.pose, measurement.sqrt_information}}; }
};

/// Relative pose between keyframes i and j: measurement = i_T_j (body frames).
struct RelativePoseFactor {
  static constexpr int kDim = 6;
  PoseMeasurement measurement;
  int dimension() const { return kDim; }
  Eigen::VectorXd evaluate(const StateRefs& x, Jacobians* jacobians) const;
  RelativePoseFactor moved(const Eigen::Isometry3d&) const { return *this; }  ///< relative: unchanged
};

/// Gaussian prior on a whole state: r = L (x (-) mean).
struct StatePrior {
  static constexpr int kDim = 15;
  imu::ImuState mean;
  Matrix15d sqrt_information = Matrix15d::Identity();
  int dimension() const { return kDim; }
  Eigen::VectorXd evaluate(const StateRefs& x, Jacobians* jacobians) const;
  StatePrior moved(const Eigen::Isometry3d& shift) const;
};

/// What marginalisation leaves of the factors of removed states: a Gaussian on the remaining
/// connected states, linear in their tangent offsets from the linearisation point,
///   r = J (x (-) x_lin) + r0,
/// with J and r0 fixed when the prior was made (first-estimate Jacobians: the information does not
/// move with later estimates, which keeps unobservable directions unobservable). The Jacobian
/// returned is the exact one of this residual (J times the inverse right Jacobian of the rotation
/// offset), so the solver sees a consistent function.
struct MarginalPrior {
  std::vector<imu::ImuState> linearisation;  ///< one per connected state, in key order
  Eigen::MatrixXd J;                         ///< rows x (15 * states)
  Eigen::VectorXd r0;
  int dimension() const { return static_cast<int>(r0.size()); }
  Eigen::VectorXd evaluate(const StateRefs& x, Jacobians* jacobians) const;
  /// The same Gaussian: linearisation points moved, J read through moved_tangent's inverse.
  MarginalPrior moved(const Eigen::Isometry3d& shift) const;
};

}  // namespace colrio::odometry
