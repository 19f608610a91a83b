#pragma once
// Square-root information matrices L (L^T L = information) for whitening residuals, robust to
// the rank-deficient and ill-conditioned inputs that degenerate geometry produces.
#include <Eigen/Core>

namespace colrio::odometry {

/// From an information matrix (e.g. a GICP Hessian) that may be singular: eigenvalues below
/// zero (round-off) are clamped to zero, so a direction without information stays unconstrained
/// instead of being invented. Throws std::invalid_argument if not square, not symmetric or not finite.
Eigen::MatrixXd sqrt_information_from_information(const Eigen::MatrixXd& information);

/// From a covariance that must be positive definite but may have huge variances (a direction
/// the sensor does not observe): eigenvalues up to max_variance give weight 1 / sqrt(eigenvalue),
/// larger ones (and infinities on the diagonal are rejected; pass a large finite number) give 0.
/// Throws std::invalid_argument if not square, not symmetric, not finite or not positive definite.
Eigen::MatrixXd sqrt_information_from_covariance(const Eigen::MatrixXd& covariance, double max_variance = 1e12);

}  // namespace colrio::odometry

namespace colrio::odometry {

/// A 6x6 registration information (rotation, translation) split along its eigenvectors into the
/// directions the scan constrains and the degenerate ones (a tunnel's axis, a corridor's length),
/// as in Zhang, Kaess and Singh, "On degeneracy of optimization-based state estimation" (2016).
struct DegeneracySplit {
  Eigen::Matrix<double, 6, 6> information;  ///< the input with degenerate eigenvalues set to zero
  Eigen::Matrix<double, 6, 6> projection;   ///< onto the well-constrained directions (identity if none degenerate)
  int degenerate_directions = 0;
};

/// Eigenvalues of `information` below `min_eigenvalue` count as degenerate: those directions are
/// left to the IMU instead of being taken from the registration. Throws like
/// sqrt_information_from_information on a bad matrix or a negative threshold.
DegeneracySplit split_degenerate_directions(const Eigen::Matrix<double, 6, 6>& information, double min_eigenvalue);

}  // namespace colrio::odometry
