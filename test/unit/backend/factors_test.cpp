#include "colrio/backend/factors.hpp"

#include <gtest/gtest.h>

#include <random>

using namespace colrio::backend;
using colrio::geometry::make_pose;
using colrio::geometry::so3_exp;

namespace {

Eigen::Isometry3d random_pose(std::mt19937& rng, double rotation_scale = 1.0) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Eigen::Vector3d phi(rotation_scale * u(rng), rotation_scale * u(rng), rotation_scale * u(rng));
  return make_pose(so3_exp(phi), Eigen::Vector3d(3 * u(rng), 3 * u(rng), 3 * u(rng)));
}

Matrix6d random_information(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Matrix6d A;
  for (int i = 0; i < 36; ++i) A(i) = u(rng);
  return A * A.transpose() + Matrix6d::Identity();
}

// Central differences of f(X (+) d) over the 6 tangent directions.
template <int Rows, typename F>
Eigen::Matrix<double, Rows, 6> numerical_jacobian(const F& f, const Eigen::Isometry3d& X) {
  Eigen::Matrix<double, Rows, 6> J;
  const double h = 1e-6;
  for (int k = 0; k < 6; ++k) {
    Vector6d d = Vector6d::Zero();
    d(k) = h;
    J.col(k) = (f(retract(X, d)) - f(retract(X, -d))) / (2 * h);
  }
  return J;
}

}  // namespace

TEST(Factors, RetractIsRightRotationAndAdditiveTranslation) {
  const Eigen::Isometry3d X = make_pose(so3_exp(Eigen::Vector3d(0.1, 0.2, 0.3)), Eigen::Vector3d(1, 2, 3));
  Vector6d d;
  d << 0.01, -0.02, 0.03, 0.5, 0.6, 0.7;
  const Eigen::Isometry3d Y = retract(X, d);
  EXPECT_TRUE(Y.linear().isApprox(X.linear() * so3_exp(d.head<3>()).toRotationMatrix(), 1e-14));
  EXPECT_TRUE(Y.translation().isApprox(X.translation() + d.tail<3>(), 1e-14));
}

TEST(Factors, BetweenErrorIsZeroAtTheMeasurementAndJacobiansMatchNumerical) {
  std::mt19937 rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Isometry3d Xi = random_pose(rng), Xj = random_pose(rng);
    BetweenFactor f{0, 1, Xi.inverse() * Xj, random_information(rng)};
    EXPECT_LT(f.error(Xi, Xj).norm(), 1e-12);
    f.measured = f.measured * make_pose(so3_exp(Eigen::Vector3d(0.3, -0.2, 0.4)), Eigen::Vector3d(0.2, 0.1, -0.3));
    Matrix6d Ji, Jj;
    f.error(Xi, Xj, &Ji, &Jj);
    const auto Ni = numerical_jacobian<6>([&](const Eigen::Isometry3d& X) { return f.error(X, Xj); }, Xi);
    const auto Nj = numerical_jacobian<6>([&](const Eigen::Isometry3d& X) { return f.error(Xi, X); }, Xj);
    EXPECT_LT((Ji - Ni).cwiseAbs().maxCoeff(), 1e-6) << "trial " << trial << "\n" << Ji << "\n\n" << Ni;
    EXPECT_LT((Jj - Nj).cwiseAbs().maxCoeff(), 1e-6) << "trial " << trial;
  }
}

TEST(Factors, BetweenErrorOrderIsRotationThenTranslation) {
  // X_j displaced from the measurement by a pure translation in i's frame: only e.tail moves.
  const Eigen::Isometry3d Xi = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d Xj = Eigen::Isometry3d::Identity();
  Xj.translation() = Eigen::Vector3d(1.0, 0.0, 0.0);
  const BetweenFactor f{0, 1, Eigen::Isometry3d::Identity(), Matrix6d::Identity()};
  const Vector6d e = f.error(Xi, Xj);
  EXPECT_LT(e.head<3>().norm(), 1e-15);
  EXPECT_NEAR(e(3), 1.0, 1e-15);
}

TEST(Factors, PriorJacobianMatchesNumerical) {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 20; ++trial) {
    const PriorFactor f{0, random_pose(rng), random_information(rng)};
    const Eigen::Isometry3d X = random_pose(rng);
    Matrix6d J;
    f.error(X, &J);
    const auto N = numerical_jacobian<6>([&](const Eigen::Isometry3d& Y) { return f.error(Y); }, X);
    EXPECT_LT((J - N).cwiseAbs().maxCoeff(), 1e-6) << "trial " << trial;
    EXPECT_LT(f.error(f.measured).norm(), 1e-12);
  }
}

TEST(Factors, RangeJacobianMatchesNumericalWithLeverArms) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    RangeFactor f;
    f.range = 2.5;
    f.variance = 0.01;
    f.arm_from = Eigen::Vector3d(0.1, -0.2, 0.3);
    f.arm_to = Eigen::Vector3d(-0.3, 0.1, 0.05);
    const Eigen::Isometry3d Xi = random_pose(rng), Xj = random_pose(rng);
    Eigen::Matrix<double, 1, 6> Ji, Jj;
    const double bias = 0.01 * trial - 0.1;
    const double e = f.error(Xi, Xj, bias, &Ji, &Jj);
    EXPECT_NEAR(e, ((Xj * f.arm_to) - (Xi * f.arm_from)).norm() + bias - f.range, 1e-12);
    auto wrap = [](double v) { return Eigen::Matrix<double, 1, 1>(v); };
    const auto Ni = numerical_jacobian<1>([&](const Eigen::Isometry3d& X) { return wrap(f.error(X, Xj, bias)); }, Xi);
    const auto Nj = numerical_jacobian<1>([&](const Eigen::Isometry3d& X) { return wrap(f.error(Xi, X, bias)); }, Xj);
    EXPECT_LT((Ji - Ni).cwiseAbs().maxCoeff(), 1e-6) << "trial " << trial;
    EXPECT_LT((Jj - Nj).cwiseAbs().maxCoeff(), 1e-6) << "trial " << trial;
  }
}
