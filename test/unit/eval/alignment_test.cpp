#include "colrio/eval/alignment.hpp"

#include "colrio/geometry/so3.hpp"

#include <gtest/gtest.h>

#include <random>

using namespace colrio::eval;

namespace {

Eigen::Matrix3Xd random_points(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-50.0, 50.0);
  Eigen::Matrix3Xd p(3, n);
  for (int i = 0; i < n; ++i) p.col(i) = Eigen::Vector3d(u(rng), u(rng), 0.1 * u(rng));
  return p;
}

Similarity3 known_transform(double scale) {
  Similarity3 s;
  s.rotation = colrio::geometry::so3_exp(Eigen::Vector3d(0.3, -1.2, 2.5)).toRotationMatrix();
  s.translation = Eigen::Vector3d(120.5, -33.25, 7.0);
  s.scale = scale;
  return s;
}

Eigen::Matrix3Xd transformed(const Similarity3& s, const Eigen::Matrix3Xd& points) {
  Eigen::Matrix3Xd out(3, points.cols());
  for (Eigen::Index i = 0; i < points.cols(); ++i) out.col(i) = s.apply(Eigen::Vector3d(points.col(i)));
  return out;
}

void expect_same(const Similarity3& a, const Similarity3& b) {
  EXPECT_LT((a.rotation - b.rotation).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((a.translation - b.translation).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_NEAR(a.scale, b.scale, 1e-12);
}

}  // namespace

TEST(Alignment, RecoversKnownRigidTransform) {
  const Eigen::Matrix3Xd source = random_points(200, 1);
  const Similarity3 truth = known_transform(1.0);
  const Similarity3 fitted = umeyama(source, transformed(truth, source), false);
  expect_same(fitted, truth);
  EXPECT_NEAR(fitted.rotation.determinant(), 1.0, 1e-12);
}

TEST(Alignment, RecoversKnownSimilarity) {
  const Eigen::Matrix3Xd source = random_points(200, 2);
  const Similarity3 truth = known_transform(0.37);
  expect_same(umeyama(source, transformed(truth, source), true), truth);
  expect_same(fit_alignment(source, transformed(truth, source), AlignmentKind::sim3), truth);
}

TEST(Alignment, Se3FitIgnoresScaleAndNoneIsIdentity) {
  const Eigen::Matrix3Xd source = random_points(50, 3);
  const Eigen::Matrix3Xd target = transformed(known_transform(2.0), source);
  EXPECT_EQ(fit_alignment(source, target, AlignmentKind::se3).scale, 1.0);
  const Similarity3 none = fit_alignment(source, target, AlignmentKind::none);
  EXPECT_EQ(none.matrix(), Eigen::Matrix4d::Identity());
}

TEST(Alignment, PlanarPointsStillFixTheRotation) {
  // Ground robots: every point at z = 0. The covariance has rank 2, which is enough.
  Eigen::Matrix3Xd source = random_points(30, 4);
  source.row(2).setZero();
  const Similarity3 truth = known_transform(1.0);
  expect_same(umeyama(source, transformed(truth, source), false), truth);
}

TEST(Alignment, MinimisesTheSumOfSquaresUnderNoise) {
  // Perturbing the fitted transform can only increase the residual.
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.5);
  const Eigen::Matrix3Xd source = random_points(100, 6);
  Eigen::Matrix3Xd target = transformed(known_transform(1.3), source);
  for (Eigen::Index i = 0; i < target.cols(); ++i) target.col(i) += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  const auto residual = [&](const Similarity3& s) { return (transformed(s, source) - target).squaredNorm(); };
  const Similarity3 best = umeyama(source, target, true);
  for (int k = 0; k < 6; ++k) {
    Eigen::Vector3d step = Eigen::Vector3d::Zero();
    step(k % 3) = k < 3 ? 1e-3 : -1e-3;
    Similarity3 turned = best;
    turned.rotation = colrio::geometry::so3_exp(step).toRotationMatrix() * best.rotation;
    Similarity3 moved = best;
    moved.translation += 10.0 * step;
    Similarity3 scaled = best;
    scaled.scale *= 1.0 + step.sum();
    EXPECT_GT(residual(turned), residual(best));
    EXPECT_GT(residual(moved), residual(best));
    EXPECT_GT(residual(scaled), residual(best));
  }
}

TEST(Alignment, DegenerateInputIsAnError) {
  Eigen::Matrix3Xd line(3, 10);
  for (int i = 0; i < 10; ++i) line.col(i) = Eigen::Vector3d(i, 2.0 * i, -i);
  EXPECT_THROW(umeyama(line, line, false), std::invalid_argument);
  EXPECT_THROW(umeyama(random_points(2, 7), random_points(2, 8), false), std::invalid_argument);
  EXPECT_THROW(umeyama(random_points(5, 7), random_points(6, 8), false), std::invalid_argument);
  EXPECT_THROW(parse_alignment_kind("affine"), std::invalid_argument);
  EXPECT_EQ(parse_alignment_kind(to_string(AlignmentKind::sim3)), AlignmentKind::sim3);
}

TEST(Alignment, AppliesToPoses) {
  const Similarity3 s = known_transform(2.0);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = colrio::geometry::so3_exp(Eigen::Vector3d(0.1, 0.2, 0.3)).toRotationMatrix();
  pose.translation() = Eigen::Vector3d(1, 2, 3);
  const Eigen::Isometry3d moved = s.apply(pose);
  EXPECT_LT((moved.translation() - s.apply(Eigen::Vector3d(1, 2, 3))).norm(), 1e-12);
  EXPECT_LT((moved.linear() - s.rotation * pose.linear()).norm(), 1e-12);
  EXPECT_EQ(Eigen::Vector3d(s.matrix().topRightCorner<3, 1>()), s.translation);
  EXPECT_LT((s.matrix().topLeftCorner<3, 3>() - 2.0 * s.rotation).norm(), 1e-15);
}
