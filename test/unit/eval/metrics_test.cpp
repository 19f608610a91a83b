#include "colrio/eval/ape.hpp"
#include "colrio/eval/drift.hpp"
#include "colrio/eval/rpe.hpp"

#include "colrio/geometry/so3.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace colrio::eval;

namespace {

Eigen::Isometry3d pose(double x, double yaw = 0.0) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, 0.0, 0.0);
  return T;
}

/// Ground truth along x in 1 m steps; the estimate moves `scale` m a step and turns `yaw_rate` a step.
PosePairs straight_line(std::size_t n, double scale, double yaw_rate = 0.0) {
  PosePairs p;
  for (std::size_t i = 0; i < n; ++i) {
    p.gt.push_back(pose(static_cast<double>(i)));
    p.est.push_back(pose(scale * static_cast<double>(i), yaw_rate * static_cast<double>(i)));
  }
  return p;
}

}  // namespace

TEST(Ape, TranslationAndRotationErrors) {
  PosePairs p = straight_line(3, 1.0);
  p.est[1].translation() += Eigen::Vector3d(0.0, 3.0, 4.0);
  p.est[2].linear() = Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const std::vector<double> t = ape_translation_errors(p);
  EXPECT_EQ(t, (std::vector<double>{0.0, 5.0, 0.0}));
  const std::vector<double> r = ape_rotation_errors_deg(p);
  EXPECT_NEAR(r[0], 0.0, 1e-12);
  EXPECT_NEAR(r[2], 0.5 * 180.0 / EIGEN_PI, 1e-10);
}

TEST(Rpe, FramesDeltaConsecutiveAndAllPairs) {
  const PosePairs p = straight_line(11, 1.1);
  RpeOptions one;
  const RelativeErrors e1 = relative_pose_errors(p, one);
  ASSERT_EQ(e1.translation.size(), 10u);
  for (double e : e1.translation) EXPECT_NEAR(e, 0.1, 1e-12);

  RpeOptions two;
  two.delta = 2;
  const RelativeErrors e2 = relative_pose_errors(p, two);
  ASSERT_EQ(e2.pairs.size(), 5u);
  EXPECT_EQ(e2.pairs[1], (std::pair<std::size_t, std::size_t>{2, 4}));
  for (double e : e2.translation) EXPECT_NEAR(e, 0.2, 1e-12);
  two.all_pairs = true;
  EXPECT_EQ(rpe_pairs(p.gt, two).size(), 9u);
}

TEST(Rpe, MetresDeltaFollowsGroundTruthTravel) {
  const PosePairs p = straight_line(11, 1.1);
  RpeOptions options;
  options.delta = 3.0;
  options.unit = DeltaUnit::metres;
  const RelativeErrors e = relative_pose_errors(p, options);
  ASSERT_EQ(e.pairs.size(), 3u);
  EXPECT_EQ(e.pairs[2], (std::pair<std::size_t, std::size_t>{6, 9}));
  for (double x : e.translation) EXPECT_NEAR(x, 0.3, 1e-12);
  options.delta = 2.5;  // the first pose at least 2.5 m on is 3 m on
  options.all_pairs = true;
  const auto pairs = rpe_pairs(p.gt, options);
  ASSERT_EQ(pairs.size(), 8u);
  EXPECT_EQ(pairs[0], (std::pair<std::size_t, std::size_t>{0, 3}));
  EXPECT_EQ(pairs[7], (std::pair<std::size_t, std::size_t>{7, 10}));
}

TEST(Rpe, RotationErrorAndBadOptions) {
  const PosePairs p = straight_line(5, 1.0, 0.01);
  const RelativeErrors e = relative_pose_errors(p, RpeOptions{});
  for (double r : e.rotation_deg) EXPECT_NEAR(r, 0.01 * 180.0 / EIGEN_PI, 1e-9);
  RpeOptions bad;
  bad.delta = 1.5;
  EXPECT_THROW(rpe_pairs(p.gt, bad), std::invalid_argument);
  bad.delta = 0.0;
  EXPECT_THROW(rpe_pairs(p.gt, bad), std::invalid_argument);
  EXPECT_EQ(parse_delta_unit("m"), DeltaUnit::metres);
  EXPECT_THROW(parse_delta_unit("km"), std::invalid_argument);
  RpeOptions long_delta;
  long_delta.delta = 10;
  EXPECT_TRUE(rpe_pairs(p.gt, long_delta).empty());
}

TEST(Drift, ScaleErrorGivesItsPercentage) {
  // 2% too long: over a segment of 101 m (the first pose beyond 100 m) the estimate overshoots by
  // 2.02 m, and KITTI divides by the nominal 100 m.
  const PosePairs p = straight_line(300, 1.02);
  const Drift d = segment_drift(p);
  EXPECT_EQ(d.segments, 20u);  // starts 0, 10, ..., 190
  EXPECT_NEAR(d.translation_percent, 2.02, 1e-9);
  EXPECT_NEAR(d.rotation_deg_per_m, 0.0, 1e-12);
}

TEST(Drift, RotationPerMetreAndSeveralLengths) {
  const PosePairs p = straight_line(300, 1.0, 0.001);
  const Drift d = segment_drift(p);
  EXPECT_NEAR(d.rotation_deg_per_m, 0.101 / 100.0 * 180.0 / EIGEN_PI, 1e-12);

  DriftOptions options;
  options.segment_lengths = {100.0, 200.0};
  options.step = 1;
  const Drift both = segment_drift(straight_line(300, 1.0), options);
  EXPECT_EQ(both.segments, (300u - 101u) + (300u - 201u));
  EXPECT_NEAR(both.translation_percent, 0.0, 1e-12);
}

TEST(Drift, TooShortGivesNoSegmentsAndBadOptionsThrow) {
  const Drift d = segment_drift(straight_line(50, 1.1));
  EXPECT_EQ(d.segments, 0u);
  EXPECT_TRUE(std::isnan(d.translation_percent));
  DriftOptions bad;
  bad.step = 0;
  EXPECT_THROW(segment_drift(straight_line(5, 1.0), bad), std::invalid_argument);
  bad.step = 1;
  bad.segment_lengths = {-1.0};
  EXPECT_THROW(segment_drift(straight_line(5, 1.0), bad), std::invalid_argument);
}
