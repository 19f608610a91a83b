// The GICP factor's Jacobian against numerical differentiation of the residual.
#include <gtest/gtest.h>

#include <random>

#include "colrio/geometry/so3.hpp"
#include "colrio/registration/covariance.hpp"
#include "colrio/registration/gicp_factor.hpp"

using namespace colrio;
using registration::GicpFactor;

namespace {

Eigen::Matrix3d random_plane_covariance(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Matrix3d A;
  for (int i = 0; i < 9; ++i) A(i / 3, i % 3) = n(rng);
  return registration::plane_regularised(A * A.transpose());
}

}  // namespace

TEST(GicpFactor, JacobianMatchesNumericalDifferentiation) {
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    geometry::Vector6d xi;
    for (int i = 0; i < 6; ++i) xi[i] = n(rng);
    const Eigen::Isometry3d T = geometry::se3_exp(xi);
    const Eigen::Vector3d a = 5.0 * Eigen::Vector3d(n(rng), n(rng), n(rng));
    const Eigen::Vector3d b = T * a + 0.3 * Eigen::Vector3d(n(rng), n(rng), n(rng));
    const registration::Matrix36d J = GicpFactor::jacobian(T, a);
    const double h = 1e-6;
    for (int k = 0; k < 6; ++k) {
      geometry::Vector6d d = geometry::Vector6d::Zero();
      d[k] = h;
      const Eigen::Vector3d numeric = (GicpFactor::residual(T * geometry::se3_exp(d), a, b) -
                                       GicpFactor::residual(T * geometry::se3_exp(-d), a, b)) / (2 * h);
      EXPECT_TRUE(numeric.isApprox(J.col(k), 1e-6)) << "column " << k << ": " << numeric.transpose()
                                                      << " vs " << J.col(k).transpose();
    }
  }
}

TEST(GicpFactor, LinearizeAccumulatesNormalEquations) {
  std::mt19937 rng(5);
  const Eigen::Matrix3d Ca = random_plane_covariance(rng), Cb = random_plane_covariance(rng);
  geometry::Vector6d xi;
  xi << 0.1, -0.2, 0.3, 1.0, 2.0, -0.5;
  const Eigen::Isometry3d T = geometry::se3_exp(xi);
  const Eigen::Vector3d a(3.0, -1.0, 2.0), b = T * a + Eigen::Vector3d(0.05, -0.02, 0.1);
  registration::LinearSystem sys;
  GicpFactor::linearize(T, a, Ca, b, Cb, sys);
  GicpFactor::linearize(T, a, Ca, b, Cb, sys);
  const Eigen::Matrix3d W = (Cb + T.linear() * Ca * T.linear().transpose()).inverse();
  const registration::Matrix36d J = GicpFactor::jacobian(T, a);
  const Eigen::Vector3d r = b - T * a;
  EXPECT_TRUE(sys.H.isApprox(2.0 * J.transpose() * W * J, 1e-12));
  EXPECT_TRUE(sys.g.isApprox(2.0 * J.transpose() * W * r, 1e-12));
  EXPECT_NEAR(sys.error, 2.0 * r.dot(W * r), 1e-9);
  EXPECT_NEAR(GicpFactor::error(T, a, Ca, b, Cb), r.dot(W * r), 1e-9);
  EXPECT_EQ(sys.inliers, 2u);
  // A Gauss-Newton step on the quadratic model lowers the error: g is the gradient's half.
  const geometry::Vector6d step = -sys.H.ldlt().solve(sys.g);
  EXPECT_LT(GicpFactor::error(T * geometry::se3_exp(0.5 * step), a, Ca, b, Cb),
            GicpFactor::error(T, a, Ca, b, Cb));
}
