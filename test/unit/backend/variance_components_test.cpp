// Variance-component estimation: the redundancy of a constructed graph exactly, the variance
// factors of two classes whose stated noise is wrong by known factors, convergence of the
// re-scaling loop, and the errors for bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <random>

#include "colrio/backend/levenberg_marquardt.hpp"
#include "colrio/backend/variance_components.hpp"
#include "colrio/geometry/so3.hpp"

namespace colrio::backend {
namespace {

Eigen::Isometry3d pose(const Eigen::Vector3d& t, const Eigen::Vector3d& rotation_vector) {
  return geometry::make_pose(geometry::so3_exp(rotation_vector), t);
}

Vector6d gaussian6(std::mt19937& rng, double sigma_rad, double sigma_m) {
  std::normal_distribution<double> n(0.0, 1.0);
  Vector6d v;
  for (int i = 0; i < 6; ++i) v(i) = n(rng) * (i < 3 ? sigma_rad : sigma_m);
  return v;
}

Matrix6d information(double sigma_rad, double sigma_m) {
  Vector6d d;
  d << Eigen::Vector3d::Constant(1.0 / (sigma_rad * sigma_rad)), Eigen::Vector3d::Constant(1.0 / (sigma_m * sigma_m));
  return d.asDiagonal();
}

int group_by_id(FactorId id, const std::vector<FactorId>& first_group) {
  return std::find(first_group.begin(), first_group.end(), id) != first_group.end() ? 0 : 1;
}

TEST(VarianceComponents, TwoEqualMeasurementsOfOnePoseEachHaveHalfTheirDimensionsRedundant) {
  // One free pose measured twice from a fixed one with equal information: H = 2 Omega, and each
  // measurement's redundancy is 6 - tr((2 Omega)^-1 Omega) = 3, whatever the probes.
  PoseGraph g;
  g.insert(0, Eigen::Isometry3d::Identity());
  g.fix(0);
  g.insert(1, pose({1.0, 0.0, 0.0}, {0.0, 0.0, 0.1}));
  const Matrix6d omega = information(0.01, 0.05);
  const FactorId a = g.add(BetweenFactor{0, 1, pose({1.0, 0.02, 0.0}, {0.0, 0.0, 0.1}), omega});
  const FactorId b = g.add(BetweenFactor{0, 1, pose({1.0, -0.02, 0.0}, {0.0, 0.0, 0.1}), omega});
  optimize(g);
  const auto c = estimate_variance_components(g, [&](FactorId id) { return id == a ? 0 : id == b ? 1 : -1; }, 2);
  ASSERT_EQ(c.size(), 2u);
  for (const auto& v : c) {
    EXPECT_EQ(v.factors, 1u);
    EXPECT_NEAR(v.redundancy, 3.0, 1e-9);
  }
  // The two measurements differ by 4 cm in y: each is 2 cm off the solution, (0.02 / 0.05)^2.
  EXPECT_NEAR(c[0].chi2, 0.16, 1e-6);
  EXPECT_NEAR(c[0].variance_factor(), 0.16 / 3.0, 1e-6);
}

// A closed loop of `n` poses around a circle: odometry between neighbours, loop closures between
// poses a quarter turn apart. The measurements' true sigmas are `odometry_true` and `loop_true`
// times the stated ones (rotation 2 mrad and translation 2 cm).
struct Circle {
  PoseGraph graph;
  std::vector<FactorId> odometry, loops;
  std::map<Key, Eigen::Isometry3d> truth;
};

Circle circle(int n, double odometry_true, double loop_true, unsigned seed) {
  constexpr double kRad = 0.002, kMetres = 0.02;
  std::mt19937 rng(seed);
  Circle c;
  for (int i = 0; i < n; ++i) {
    const double a = 2.0 * M_PI * i / n;
    c.truth[i] = pose({20.0 * std::cos(a), 20.0 * std::sin(a), 0.0}, {0.0, 0.0, a + M_PI / 2});
  }
  auto measured = [&](int i, int j, double factor) {
    return c.truth[i].inverse() * c.truth[j] *
           geometry::se3_exp(gaussian6(rng, factor * kRad, factor * kMetres));
  };
  Eigen::Isometry3d X = c.truth[0];
  c.graph.insert(0, X);
  c.graph.fix(0);
  for (int i = 1; i < n; ++i) {
    const Eigen::Isometry3d Z = measured(i - 1, i, odometry_true);
    X = X * Z;
    c.graph.insert(i, X);  // dead reckoning: the start the solver gets
    c.odometry.push_back(c.graph.add(BetweenFactor{Key(i - 1), Key(i), Z, information(kRad, kMetres)}, true));
  }
  for (int i = 0; i < n; i += 2) {
    const int j = (i + n / 4) % n;
    c.loops.push_back(c.graph.add(BetweenFactor{Key(i), Key(j), measured(i, j, loop_true), information(kRad, kMetres)}));
  }
  return c;
}

TEST(VarianceComponents, FindTheFactorsByWhichTwoClassesAreStatedTooLooseAndTooTight) {
  // Odometry really half as noisy as stated (variance factor 0.25), loops twice as noisy (4).
  Circle c = circle(200, 0.5, 2.0, 7);
  optimize(c.graph);
  const auto v = estimate_variance_components(
      c.graph, [&](FactorId id) { return group_by_id(id, c.odometry); }, 2);
  // One step is biased towards the stated weights (the solution is weighted by them: the loops,
  // stated too tight, pull the odometry's residuals up), but its directions are right.
  std::printf("first step: odometry %.3f, loops %.3f\n", v[0].variance_factor(), v[1].variance_factor());
  EXPECT_LT(v[0].variance_factor(), 1.0);
  EXPECT_GT(v[1].variance_factor(), 1.0);
  // Redundancies: every measurement dimension shares in them, their sum is m - n.
  const double m = 6.0 * static_cast<double>(c.odometry.size() + c.loops.size());
  const double n = 6.0 * 199.0;
  EXPECT_NEAR(v[0].redundancy + v[1].redundancy, m - n, 0.05 * (m - n));

  // Iterated, the scales converge to the true factors.
  double odometry_scale = 1.0, loop_scale = 1.0;
  for (int round = 0; round < 12; ++round) {
    const auto w = estimate_variance_components(
        c.graph, [&](FactorId id) { return group_by_id(id, c.odometry); }, 2, {64, static_cast<std::uint64_t>(round + 1)});
    const double so = 1.0 / w[0].variance_factor(), sl = 1.0 / w[1].variance_factor();
    odometry_scale *= so;
    loop_scale *= sl;
    for (const FactorId id : c.odometry) c.graph.scale_information(id, so);
    for (const FactorId id : c.loops) c.graph.scale_information(id, sl);
    optimize(c.graph);
  }
  std::printf("converged: odometry %.3f, loops %.3f\n", 1.0 / odometry_scale, 1.0 / loop_scale);
  EXPECT_NEAR(1.0 / odometry_scale, 0.25, 0.25 * 0.25);
  EXPECT_NEAR(1.0 / loop_scale, 4.0, 4.0 * 0.25);
}

TEST(VarianceComponents, WeightsOfZeroLeaveFactorsOutAndBadInputIsNamed) {
  Circle c = circle(40, 1.0, 1.0, 3);
  optimize(c.graph);
  for (const FactorId id : c.loops) c.graph.set_weight(id, 0.0);
  const auto v = estimate_variance_components(c.graph, [&](FactorId id) { return group_by_id(id, c.odometry); }, 2);
  EXPECT_EQ(v[1].factors, 0u);
  EXPECT_EQ(v[1].redundancy, 0.0);
  EXPECT_EQ(v[1].variance_factor(), 1.0);  // nothing checks it: nothing to estimate
  // A chain with no loops: the odometry is not checked by anything.
  EXPECT_NEAR(v[0].redundancy, 0.0, 1e-6);

  EXPECT_THROW(estimate_variance_components(c.graph, [](FactorId) { return 2; }, 2), std::out_of_range);
  EXPECT_THROW(estimate_variance_components(c.graph, [](FactorId) { return 0; }, 1, {0, 1}), std::invalid_argument);
  PoseGraph loose = c.graph;
  loose.insert(1000, Eigen::Isometry3d::Identity());  // tied to nothing: H is singular
  EXPECT_THROW(estimate_variance_components(loose, [](FactorId) { return 0; }, 1), std::runtime_error);
}

TEST(PoseGraphScaleInformation, ScalesInformationOrVarianceAndKeepsIdAndWeight) {
  PoseGraph g;
  g.insert(0, Eigen::Isometry3d::Identity());
  g.insert(1, Eigen::Isometry3d::Identity());
  const FactorId b = g.add(BetweenFactor{0, 1, Eigen::Isometry3d::Identity(), Matrix6d::Identity()});
  const FactorId r = g.add(RangeFactor{0, 1, 1.0, 0.04, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), std::nullopt});
  g.set_weight(b, 0.5);
  g.scale_information(b, 4.0);
  g.scale_information(r, 4.0);
  EXPECT_EQ(std::get<BetweenFactor>(g.factor(b)).information, 4.0 * Matrix6d::Identity());
  EXPECT_DOUBLE_EQ(std::get<RangeFactor>(g.factor(r)).variance, 0.01);
  EXPECT_EQ(g.weight(b), 0.5);
  EXPECT_THROW(g.scale_information(b, 0.0), std::invalid_argument);
  EXPECT_THROW(g.scale_information(b, std::nan("")), std::invalid_argument);
  EXPECT_THROW(g.scale_information(99, 2.0), std::out_of_range);
}

}  // namespace
}  // namespace colrio::backend
