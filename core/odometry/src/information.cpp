#include "colrio/odometry/information.hpp"

#include <cmath>
#include <stdexcept>

#include <Eigen/Eigenvalues>

namespace colrio::odometry {

namespace {
void check_symmetric(const Eigen::MatrixXd& m, const char* what) {
  if (m.rows() != m.cols() || m.rows() == 0) throw std::invalid_argument(std::string(what) + ": not a square matrix");
  if (!m.allFinite()) throw std::invalid_argument(std::string(what) + ": not finite");
  const double scale = std::max(1.0, m.cwiseAbs().maxCoeff());
  if ((m - m.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale)
    throw std::invalid_argument(std::string(what) + ": not symmetric");
}
}  // namespace

Eigen::MatrixXd sqrt_information_from_information(const Eigen::MatrixXd& information) {
  check_symmetric(information, "information matrix");
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(0.5 * (information + information.transpose()));
  const Eigen::VectorXd d = eig.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  return d.asDiagonal() * eig.eigenvectors().transpose();
}

Eigen::MatrixXd sqrt_information_from_covariance(const Eigen::MatrixXd& covariance, double max_variance) {
  check_symmetric(covariance, "covariance");
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(0.5 * (covariance + covariance.transpose()));
  const Eigen::VectorXd& lambda = eig.eigenvalues();
  if (!(lambda.minCoeff() > 0.0)) throw std::invalid_argument("covariance: not positive definite");
  Eigen::VectorXd w(lambda.size());
  for (Eigen::Index i = 0; i < lambda.size(); ++i) w[i] = lambda[i] > max_variance ? 0.0 : 1.0 / std::sqrt(lambda[i]);
  return w.asDiagonal() * eig.eigenvectors().transpose();
}

}  // namespace colrio::odometry

namespace colrio::odometry {

DegeneracySplit split_degenerate_directions(const Eigen::Matrix<double, 6, 6>& information, double min_eigenvalue) {
  check_symmetric(information, "registration information");
  if (!(min_eigenvalue >= 0.0)) throw std::invalid_argument("registration information: negative degeneracy threshold");
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(0.5 * (information + information.transpose()));
  Eigen::Matrix<double, 6, 1> kept = eig.eigenvalues().cwiseMax(0.0);
  Eigen::Matrix<double, 6, 1> selected = Eigen::Matrix<double, 6, 1>::Ones();
  DegeneracySplit split;
  for (int i = 0; i < 6; ++i) {
    if (kept[i] < min_eigenvalue) {
      kept[i] = 0.0;
      selected[i] = 0.0;
      ++split.degenerate_directions;
    }
  }
  const auto& V = eig.eigenvectors();
  split.information = V * kept.asDiagonal() * V.transpose();
  split.projection = V * selected.asDiagonal() * V.transpose();
  return split;
}

}  // namespace colrio::odometry
