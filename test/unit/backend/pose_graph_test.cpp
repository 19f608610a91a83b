#include "colrio/backend/pose_graph.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "colrio/backend/chi_square.hpp"

using namespace colrio::backend;

namespace {
Eigen::Isometry3d translation(double x, double y, double z) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}
Eigen::Isometry3d yaw(double theta) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return T;
}
}  // namespace

TEST(PoseGraph, Chi2OfATinyGraphEqualsAHandComputation) {
  PoseGraph g;
  g.insert(0, Eigen::Isometry3d::Identity());
  g.insert(1, translation(1.0, 0.0, 0.0));
  g.insert(2, translation(1.0, 0.0, 0.0) * yaw(0.1));
  // Edge 0->1 measures x = 1.2: translation error -0.2 along x, information 4 on x.
  Matrix6d info01 = Matrix6d::Identity();
  info01(3, 3) = 4.0;
  g.add(BetweenFactor{0, 1, translation(1.2, 0.0, 0.0), info01});
  // Edge 1->2 measures no motion: rotation error 0.1 about z, information 9 on yaw.
  Matrix6d info12 = Matrix6d::Identity();
  info12(2, 2) = 9.0;
  g.add(BetweenFactor{1, 2, Eigen::Isometry3d::Identity(), info12});
  // chi2 = 1/2 (4 * 0.2^2 + 9 * 0.1^2) = 1/2 (0.16 + 0.09) = 0.125
  EXPECT_NEAR(g.chi2(), 0.125, 1e-12);

  // A rotated measurement frame: error of Z^-1 Xi^-1 Xj is in Z's frame. Z = yaw(pi/2) with
  // X_j = X_i: R_err = yaw(-pi/2), t_err = 0: rotation error -pi/2 about z, information 1.
  PoseGraph h;
  h.insert(0, Eigen::Isometry3d::Identity());
  h.insert(1, translation(0.0, 1.0, 0.0));
  h.add(BetweenFactor{0, 1, yaw(M_PI / 2) * translation(1.0, 0.0, 0.0), Matrix6d::Identity()});
  // Z^-1 X_j = translation(-1,0,0) yaw(-pi/2) translation(0,1,0) = yaw(-pi/2) with t = (-1,0,0)+R(0,1,0)
  const Eigen::Isometry3d E = (yaw(M_PI / 2) * translation(1.0, 0.0, 0.0)).inverse() * translation(0.0, 1.0, 0.0);
  const double expected = 0.5 * (std::pow(M_PI / 2, 2) + E.translation().squaredNorm());
  EXPECT_NEAR(h.chi2(), expected, 1e-12);
  EXPECT_NEAR(E.translation().norm(), 0.0, 1e-12);  // the measured translation is explained exactly
}

TEST(PoseGraph, WeightsFollowFactorIdsAfterRemoval) {
  PoseGraph g;
  for (Key k = 0; k < 5; ++k) g.insert(k, translation(double(k), 0.0, 0.0));
  std::vector<FactorId> ids;
  for (Key k = 0; k + 1 < 5; ++k) ids.push_back(g.add(BetweenFactor{k, k + 1, translation(1.0, 0, 0), Matrix6d::Identity()}));
  g.set_weight(ids[0], 0.1);
  g.set_weight(ids[2], 0.3);
  g.set_weight(ids[3], 0.4);
  g.remove(ids[1]);
  EXPECT_FALSE(g.contains_factor(ids[1]));
  EXPECT_DOUBLE_EQ(g.weight(ids[0]), 0.1);
  EXPECT_DOUBLE_EQ(g.weight(ids[2]), 0.3);
  EXPECT_DOUBLE_EQ(g.weight(ids[3]), 0.4);
  EXPECT_EQ(std::get<BetweenFactor>(g.factor(ids[2])).from, 2U);
  // New ids are never reused.
  const FactorId fresh = g.add(BetweenFactor{1, 2, translation(1.0, 0, 0), Matrix6d::Identity()});
  EXPECT_NE(fresh, ids[1]);
  EXPECT_DOUBLE_EQ(g.weight(fresh), 1.0);
  EXPECT_THROW(g.weight(ids[1]), std::out_of_range);
  EXPECT_THROW(g.remove(ids[1]), std::out_of_range);
  EXPECT_THROW(g.set_weight(ids[0], 1.5), std::invalid_argument);
  EXPECT_THROW(g.add(BetweenFactor{0, 99, Eigen::Isometry3d::Identity(), Matrix6d::Identity()}), std::out_of_range);
  EXPECT_THROW(g.add(BetweenFactor{0, 1, Eigen::Isometry3d::Identity(), -Matrix6d::Identity()}), std::invalid_argument);
  RangeFactor bad_range;
  bad_range.from = 0;
  bad_range.to = 1;
  bad_range.variance = 0.0;
  EXPECT_THROW(g.add(bad_range), std::invalid_argument);
  // Scalar variables live in a key space of their own.
  RangeFactor biased;
  biased.from = 0;
  biased.to = 1;
  biased.range = 1.0;
  biased.variance = 0.01;
  biased.bias = 0;
  EXPECT_THROW(g.add(biased), std::out_of_range);
  EXPECT_THROW(g.add(ScalarPriorFactor{0, 0.0, 0.01}), std::out_of_range);
  g.insert_scalar(0, 0.05);
  const FactorId range_id = g.add(biased);
  EXPECT_NEAR(g.squared_mahalanobis(range_id), std::pow(g.pose(1).translation().norm() + 0.05 - 1.0, 2) / 0.01, 1e-12);
  EXPECT_THROW(g.add(ScalarPriorFactor{0, 0.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(g.add(ScalarPriorFactor{0, std::nan(""), 0.01}), std::invalid_argument);
  EXPECT_NEAR(g.squared_mahalanobis(g.add(ScalarPriorFactor{0, 0.02, 0.01})), 0.03 * 0.03 / 0.01, 1e-15);
  EXPECT_THROW(g.scalar(7), std::out_of_range);
  EXPECT_THROW(g.set_scalar(7, 1.0), std::out_of_range);
}

TEST(ChiSquare, QuantilesMatchTables) {
  EXPECT_NEAR(chi_square_quantile(0.99, 6), 16.8119, 1e-3);
  EXPECT_NEAR(chi_square_quantile(0.99, 3), 11.3449, 1e-3);
  EXPECT_NEAR(chi_square_quantile(0.95, 1), 3.8415, 1e-3);
  EXPECT_NEAR(chi_square_cdf(chi_square_quantile(0.9, 10), 10), 0.9, 1e-9);
  EXPECT_THROW(chi_square_quantile(1.0, 3), std::invalid_argument);
}
