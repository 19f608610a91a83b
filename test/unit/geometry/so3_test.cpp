#include "colrio/geometry/so3.hpp"

#include <gtest/gtest.h>

#include <random>

using namespace colrio::geometry;

namespace {
Eigen::Vector3d random_vector(std::mt19937& rng, double scale) {
  std::uniform_real_distribution<double> u(-scale, scale);
  return {u(rng), u(rng), u(rng)};
}
}  // namespace

TEST(So3, ExpLogRoundTrip) {
  std::mt19937 rng(1);
  for (double scale : {1e-9, 1e-6, 1e-3, 0.5, 1.5}) {
    for (int i = 0; i < 50; ++i) {
      const Eigen::Vector3d phi = random_vector(rng, scale);
      EXPECT_LT((so3_log(so3_exp(phi)) - phi).norm(), 1e-12 + 1e-9 * phi.norm()) << scale;
    }
  }
}

TEST(So3, ExpMatchesAngleAxis) {
  const Eigen::Vector3d phi(0.3, -0.2, 1.1);
  const Eigen::Quaterniond q(Eigen::AngleAxisd(phi.norm(), phi.normalized()));
  EXPECT_LT(so3_exp(phi).angularDistance(q), 1e-14);
}

TEST(So3, LogNearPi) {
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, 3).normalized();
  const Eigen::Vector3d phi = axis * (M_PI - 1e-7);
  EXPECT_LT((so3_log(so3_exp(phi)) - phi).norm(), 1e-9);
}

TEST(So3, RightJacobianFirstOrder) {
  std::mt19937 rng(2);
  for (int i = 0; i < 20; ++i) {
    const Eigen::Vector3d phi = random_vector(rng, 1.0);
    const Eigen::Vector3d d = random_vector(rng, 1e-6);
    const Eigen::Quaterniond lhs = so3_exp(phi + d);
    const Eigen::Quaterniond rhs = so3_exp(phi) * so3_exp(so3_right_jacobian(phi) * d);
    EXPECT_LT(lhs.angularDistance(rhs), 1e-11);
    EXPECT_LT((so3_right_jacobian(phi) * so3_right_jacobian_inverse(phi) -
               Eigen::Matrix3d::Identity()).norm(), 1e-12);
  }
}

TEST(Se3, ExpLogRoundTrip) {
  std::mt19937 rng(3);
  for (int i = 0; i < 50; ++i) {
    Vector6d xi;
    xi.head<3>() = random_vector(rng, 1.2);
    xi.tail<3>() = random_vector(rng, 10.0);
    EXPECT_LT((se3_log(se3_exp(xi)) - xi).norm(), 1e-10);
  }
}
