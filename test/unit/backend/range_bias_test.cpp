// A robot pair's constant range bias as a scalar variable: LM recovers it with the pose the ranges
// place, where ranges taken as unbiased move that pose; a local update holds it and a whole-graph
// solve moves it.
#include <gtest/gtest.h>

#include <cmath>
#include <optional>
#include <random>

#include "colrio/backend/incremental_solver.hpp"
#include "colrio/backend/levenberg_marquardt.hpp"

namespace colrio::backend {
namespace {

constexpr double kBias = 0.1;     // m: every range of the pair reads this much too long
constexpr double kNoise = 0.01;   // m, one sigma
constexpr Key kBiasKey = 0;

RangeFactor range(Key from, Key to, double measured, std::optional<Key> bias) {
  RangeFactor r;
  r.from = from;
  r.to = to;
  r.range = measured;
  r.variance = kNoise * kNoise;
  r.bias = bias;
  return r;
}

Eigen::Isometry3d at(double x, double y, double z) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

// Robot 0 is one free pose at key 0 (truly at the origin); robot 1's poses (keys 1..36) are fixed
// on a half circle on one side of it, at several heights, and range to it. From one side only, ranges that read
// too long push robot 0 away from them, and the bias and that push differ in how they grow with
// the bearing (a bias is the same along every bearing, a shift along x is not).
PoseGraph half_circle(bool estimate_bias) {
  PoseGraph g;
  g.insert(0, at(0.4, 0.3, 0.2));  // robot 0's initial guess, off the truth (the origin)
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, kNoise);
  if (estimate_bias) {
    g.add_scalar_with_prior(kBiasKey, 0.0, 0.1 * 0.1);
  }
  for (int k = 1; k <= 36; ++k) {
    const double bearing = -M_PI / 2 + M_PI * (k - 1) / 35.0;
    const Eigen::Isometry3d X = at(10.0 * std::cos(bearing), 10.0 * std::sin(bearing), 3.0 * ((k % 3) - 1));
    g.insert(k, X);
    g.fix(k);
    g.add(range(static_cast<Key>(k), 0, X.translation().norm() + kBias + noise(rng),
                estimate_bias ? std::optional<Key>(kBiasKey) : std::nullopt));
  }
  return g;
}

TEST(RangeBias, LevenbergMarquardtRecoversTheBiasAndThePoseItWouldMove) {
  PoseGraph unbiased = half_circle(false);
  optimize(unbiased);
  // Taken as unbiased, the long ranges push robot 0 away from robot 1 by about the bias.
  EXPECT_GT(unbiased.pose(0).translation().norm(), 0.5 * kBias);

  PoseGraph g = half_circle(true);
  const OptimizationSummary s = optimize(g);
  EXPECT_TRUE(s.converged) << s.message;
  EXPECT_NEAR(g.scalar(kBiasKey), kBias, 0.01);
  EXPECT_LT(g.pose(0).translation().norm(), 0.01);
  // Every range then fits to its noise.
  for (const auto& [id, e] : g.factors()) {
    if (std::holds_alternative<RangeFactor>(e.factor)) {
      EXPECT_LT(g.squared_mahalanobis(id), 16.0);
    }
  }
}

TEST(RangeBias, ThePriorHoldsABiasTheGeometryCannotTellFromThePose) {
  // Ranges from one bearing only: a bias and a shift along it are the same thing, and the prior
  // decides. A tight prior keeps the bias near zero, a loose one lets it take the misfit.
  auto one_bearing = [](double prior_sigma) {
    PoseGraph g;
    g.insert(0, Eigen::Isometry3d::Identity());
    g.add_scalar_with_prior(kBiasKey, 0.0, prior_sigma * prior_sigma);
    for (int k = 1; k <= 10; ++k) {
      g.insert(k, at(5.0 + k, 0.0, 0.0));
      g.fix(k);
      g.add(range(static_cast<Key>(k), 0, 5.0 + k + kBias, kBiasKey));
    }
    // A weak prior on robot 0's position, ten times looser than the bias prior of the tight case.
    Matrix6d info = Matrix6d::Identity();
    info.bottomRightCorner<3, 3>() *= 1.0 / (0.1 * 0.1);
    g.add(PriorFactor{0, Eigen::Isometry3d::Identity(), info}, true);
    optimize(g);
    return g;
  };
  const PoseGraph tight = one_bearing(0.01), loose = one_bearing(1.0);
  EXPECT_LT(std::abs(tight.scalar(kBiasKey)), 0.02);
  EXPECT_NEAR(std::abs(tight.pose(0).translation().x()), kBias, 0.02);
  EXPECT_NEAR(loose.scalar(kBiasKey), kBias, 0.01);
  EXPECT_LT(loose.pose(0).translation().norm(), 0.01);
}

TEST(RangeBias, ALocalUpdateHoldsTheBiasAndTheWholeGraphMovesIt) {
  PoseGraph g = half_circle(true);
  for (int k = 1; k <= 36; ++k) g.unfix(k);
  // Robot 1's poses chained by exact odometry (known inliers), its first pose fixed.
  for (int k = 2; k <= 36; ++k)
    g.add(BetweenFactor{static_cast<Key>(k - 1), static_cast<Key>(k), g.pose(k - 1).inverse() * g.pose(k),
                        Matrix6d::Identity() * 1e6},
          true);
  g.fix(1);
  IncrementalSolverOptions options;
  options.window = 2;
  // Wide gates: the held bias below leaves every range 3 sigma off, which must neither widen the
  // window nor reject the new range; this test is about the window itself.
  options.border_probability = 1.0 - 1e-12;
  options.gnc.inlier_probability = 1.0 - 1e-9;
  IncrementalSolver solver(options);
  // The first update takes every factor in, so it frees every pose: the whole graph.
  const IncrementalSummary first = solver.update(g);
  EXPECT_TRUE(first.whole_graph);
  EXPECT_NEAR(g.scalar(kBiasKey), kBias, 0.01);
  // A new range in a window: the bias stays where it is.
  g.set_scalar(kBiasKey, 0.07);
  g.add(range(20, 0, (g.pose(20).translation() - g.pose(0).translation()).norm() + kBias, kBiasKey));
  const IncrementalSummary local = solver.update(g);
  EXPECT_FALSE(local.whole_graph);
  EXPECT_EQ(g.scalar(kBiasKey), 0.07);
  // The full GNC run moves it back.
  solver.solve_all(g);
  EXPECT_NEAR(g.scalar(kBiasKey), kBias, 0.01);
}

}  // namespace
}  // namespace colrio::backend
