// GICP end to end: the real scan pair from a perturbed start, failure on unrelated clouds, the
// Hessian on a degenerate corridor, thread-count independence and bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iostream>
#include <random>
#include <stdexcept>

#include <Eigen/Eigenvalues>

#include "colrio/geometry/so3.hpp"
#include "colrio/io/pcd.hpp"
#include "colrio/registration/gicp.hpp"

using namespace colrio;
using registration::Gicp;
using registration::GicpCloud;
using registration::GicpResult;
using registration::GicpSettings;
using registration::KdTreeTarget;

namespace {

const std::string kData = COLRIO_SHARED_DATA;

Eigen::Isometry3d read_reference() {
  std::ifstream in(kData + "/scans/relative.txt");
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) in >> m(i / 4, i % 4);
  Eigen::Isometry3d T;
  T.matrix() = m;
  T.linear() = Eigen::Quaterniond(m.topLeftCorner<3, 3>()).normalized().toRotationMatrix();
  return T;
}

double translation_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.inverse() * b).translation().norm();
}
double rotation_error_deg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return geometry::so3_log(Eigen::Matrix3d((a.inverse() * b).linear())).norm() * 180.0 / M_PI;
}

// 0.5 m and 10 degrees away from the identity.
Eigen::Isometry3d perturbation() {
  Eigen::Isometry3d P = Eigen::Isometry3d::Identity();
  P.linear() = geometry::so3_exp(Eigen::Vector3d(0.3, -0.2, 1.0).normalized() * (10.0 * M_PI / 180.0))
                   .toRotationMatrix();
  P.translation() = Eigen::Vector3d(1.0, 1.0, 0.2).normalized() * 0.5;
  return P;
}

geometry::PointCloud transformed(const geometry::PointCloud& c, const Eigen::Isometry3d& T) {
  geometry::PointCloud out = c;
  for (auto& p : out.xyz) p = (T * p.cast<double>()).cast<float>();
  return out;
}

// Random samples of a box corridor along x: walls y = +-2, floor z = 0, ceiling z = 3.
geometry::PointCloud corridor(unsigned seed, std::size_t n) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> x(-20.f, 20.f), y(-2.f, 2.f), z(0.f, 3.f);
  std::uniform_int_distribution<int> face(0, 3);
  geometry::PointCloud c;
  for (std::size_t i = 0; i < n; ++i) {
    switch (face(rng)) {
      case 0: c.xyz.emplace_back(x(rng), -2.f, z(rng)); break;
      case 1: c.xyz.emplace_back(x(rng), 2.f, z(rng)); break;
      case 2: c.xyz.emplace_back(x(rng), y(rng), 0.f); break;
      default: c.xyz.emplace_back(x(rng), y(rng), 3.f); break;
    }
  }
  return c;
}

class RealPair : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    target_raw_ = new geometry::PointCloud(io::read_pcd(kData + "/scans/251370668.pcd"));
    source_raw_ = new geometry::PointCloud(io::read_pcd(kData + "/scans/251371071.pcd"));
  }
  static void TearDownTestSuite() {
    delete target_raw_;
    delete source_raw_;
  }
  static geometry::PointCloud* target_raw_;
  static geometry::PointCloud* source_raw_;
};
geometry::PointCloud* RealPair::target_raw_ = nullptr;
geometry::PointCloud* RealPair::source_raw_ = nullptr;

}  // namespace

TEST_F(RealPair, ConvergesFromPerturbedStartWithAndWithoutIntensity) {
  const Eigen::Isometry3d reference = read_reference();
  for (bool intensity : {true, false}) {
    GicpSettings settings;
    settings.use_intensity = intensity;
    Gicp gicp(settings);
    KdTreeTarget target;
    gicp.build_target(*target_raw_, target);
    ASSERT_TRUE(target.cloud().has_intensity());
    GicpCloud source;
    gicp.preprocess(*source_raw_, source);
    for (const Eigen::Isometry3d& start : {Eigen::Isometry3d(Eigen::Isometry3d::Identity()),
                                           Eigen::Isometry3d(reference * perturbation())}) {
      const GicpResult r = gicp.align(target, source, start);
      SCOPED_TRACE(intensity ? "intensity on" : "intensity off");
      EXPECT_TRUE(r.converged);
      EXPECT_TRUE(r.accepted) << r.failure;
      EXPECT_LT(translation_error(reference, r.pose), 0.05);
      EXPECT_LT(rotation_error_deg(reference, r.pose), 1.0);
      EXPECT_GT(r.inlier_ratio, 0.8);
      EXPECT_LT(r.iterations, settings.max_iterations);
      // The pair is well constrained: the Hessian is positive definite.
      EXPECT_GT(Eigen::SelfAdjointEigenSolver<geometry::Matrix6d>(r.hessian).eigenvalues()[0], 0.0);
    }
  }
}

TEST_F(RealPair, SameResultForOneAndTwoThreads) {
  GicpResult results[2];
  for (int threads : {1, 2}) {
    GicpSettings settings;
    settings.num_threads = threads;
    Gicp gicp(settings);
    KdTreeTarget target;
    gicp.build_target(*target_raw_, target);
    GicpCloud source;
    gicp.preprocess(*source_raw_, source);
    results[threads - 1] = gicp.align(target, source, Eigen::Isometry3d::Identity());
  }
  EXPECT_TRUE(results[0].pose.matrix() == results[1].pose.matrix());
  EXPECT_EQ(results[0].num_inliers, results[1].num_inliers);
}

TEST_F(RealPair, ReportsFailureOnUnrelatedClouds) {
  Gicp gicp;
  KdTreeTarget target;
  gicp.build_target(*target_raw_, target);
  GicpCloud source;

  // A real scan of a different place (Nebula's VLP-16 reference), started at identity.
  const geometry::PointCloud other = io::read_pcd(kData + "/rosbag2/vlp16_decoded_reference.pcd");
  gicp.preprocess(other, source);
  GicpResult r = gicp.align(target, source, Eigen::Isometry3d::Identity());
  EXPECT_FALSE(r.accepted) << "inlier ratio " << r.inlier_ratio << " fitness " << r.fitness;
  EXPECT_FALSE(r.failure.empty());
  std::cerr << "other scan: " << r.failure << "\n";

  // The same different scan, far shifted and rotated: nothing within reach.
  Eigen::Isometry3d far = Eigen::Isometry3d::Identity();
  far.linear() = geometry::so3_exp(Eigen::Vector3d(0.0, 0.0, 2.0)).toRotationMatrix();
  far.translation() = Eigen::Vector3d(60.0, -40.0, 5.0);
  gicp.preprocess(transformed(other, far), source);
  r = gicp.align(target, source, Eigen::Isometry3d::Identity());
  EXPECT_FALSE(r.accepted);
  EXPECT_LT(r.inlier_ratio, 0.1);
  std::cerr << "far copy: " << r.failure << "\n";

  // A synthetic scene (a corridor) placed in the street.
  gicp.preprocess(corridor(4, 30000), source);
  r = gicp.align(target, source, Eigen::Isometry3d::Identity());
  EXPECT_FALSE(r.accepted) << "inlier ratio " << r.inlier_ratio << " fitness " << r.fitness;
  std::cerr << "corridor in the street: " << r.failure << "\n";

  // And the real source scan, for contrast, is accepted by the same thresholds.
  gicp.preprocess(*source_raw_, source);
  EXPECT_TRUE(gicp.align(target, source, Eigen::Isometry3d::Identity()).accepted);
}

TEST(Gicp, CorridorHessianShowsTheDegenerateDirection) {
  GicpSettings settings;
  settings.voxel_size = 0.2;
  Gicp gicp(settings);
  KdTreeTarget target;
  gicp.build_target(corridor(1, 40000), target);
  Eigen::Isometry3d truth = Eigen::Isometry3d::Identity();
  truth.linear() = geometry::so3_exp(Eigen::Vector3d(0.0, 0.0, 0.03)).toRotationMatrix();
  truth.translation() = Eigen::Vector3d(0.0, 0.15, -0.1);
  GicpCloud source;
  gicp.preprocess(transformed(corridor(2, 40000), truth.inverse()), source);  // source = T^-1 * world
  const GicpResult r = gicp.align(target, source, Eigen::Isometry3d::Identity());
  ASSERT_TRUE(r.accepted) << r.failure;
  // The constrained directions are recovered ...
  EXPECT_NEAR(r.pose.translation().y(), 0.15, 0.02);
  EXPECT_NEAR(r.pose.translation().z(), -0.1, 0.02);
  EXPECT_LT(rotation_error_deg(truth, r.pose), 0.5);
  // ... and the translation block of the Hessian is weakest along the corridor (x), by orders of
  // magnitude: the caller sees that GICP does not constrain it.
  const Eigen::Matrix3d Htt = r.hessian.bottomRightCorner<3, 3>();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(Htt);
  EXPECT_GT(std::abs(es.eigenvectors().col(0).x()), 0.99);
  EXPECT_LT(es.eigenvalues()[0], 1e-2 * es.eigenvalues()[1]);
}

// The Hessian split by target labels: walls (|y| = 2) and floor/ceiling of the corridor. The
// shares add up to the whole, and each holds what its surfaces see: the walls y, not z; the
// floor and ceiling z, not y.
TEST(Gicp, HessianByLabelSplitsTheInformationBySurface) {
  GicpSettings settings;
  settings.voxel_size = 0.2;
  Gicp gicp(settings);
  KdTreeTarget target;
  gicp.build_target(corridor(1, 40000), target);
  GicpCloud source;
  gicp.preprocess(corridor(2, 40000), source);
  const GicpResult r = gicp.align(target, source, Eigen::Isometry3d::Identity());
  ASSERT_TRUE(r.accepted) << r.failure;
  std::vector<int> labels;
  for (const auto& p : target.cloud().points) labels.push_back(std::fabs(p.y()) > 1.999f ? 0 : 1);  // on a wall (voxel centroids)
  const std::vector<geometry::Matrix6d> shares = gicp.hessian_by_label(target, source, labels, 2);
  ASSERT_EQ(shares.size(), 2u);
  EXPECT_LT((shares[0] + shares[1] - r.hessian).norm(), 1e-9 * r.hessian.norm());
  const auto translation = [](const geometry::Matrix6d& H, int axis) { return H(3 + axis, 3 + axis); };
  EXPECT_LT(translation(shares[0], 2), 1e-2 * translation(shares[0], 1));  // walls: y, not z
  EXPECT_LT(translation(shares[1], 1), 1e-2 * translation(shares[1], 2));  // floor, ceiling: z, not y
  labels.front() = 2;
  EXPECT_THROW(gicp.hessian_by_label(target, source, labels, 2), std::invalid_argument);
  labels.pop_back();
  EXPECT_THROW(gicp.hessian_by_label(target, source, labels, 2), std::invalid_argument);
}

TEST(Gicp, BadInput) {
  GicpSettings bad;
  bad.max_correspondence_distance = 0.0;
  EXPECT_THROW(Gicp{bad}, std::invalid_argument);
  bad = GicpSettings{};
  bad.num_threads = 0;
  EXPECT_THROW(Gicp{bad}, std::invalid_argument);

  Gicp gicp;
  KdTreeTarget target;
  gicp.build_target(corridor(1, 5000), target);
  GicpCloud source;
  source.points = {Eigen::Vector3f::Zero()};  // no covariances
  EXPECT_THROW(gicp.align(target, source, Eigen::Isometry3d::Identity()), std::invalid_argument);
  const GicpResult empty = gicp.align(target, GicpCloud{}, Eigen::Isometry3d::Identity());
  EXPECT_FALSE(empty.accepted);
  EXPECT_EQ(empty.failure, "empty source");
  gicp.preprocess(corridor(2, 5000), source);
  Eigen::Isometry3d nan_pose = Eigen::Isometry3d::Identity();
  nan_pose.translation().x() = std::nan("");
  EXPECT_THROW(gicp.align(target, source, nan_pose), std::invalid_argument);
  EXPECT_THROW(KdTreeTarget(GicpCloud{{Eigen::Vector3f::Zero()}, {}, {}}), std::invalid_argument);

  // Non-finite and out-of-range points are dropped by preprocessing, not passed to the search.
  GicpSettings cropping;
  cropping.min_range = 1.0;
  cropping.max_range = 15.0;
  Gicp cropped(cropping);
  geometry::PointCloud with_nan = corridor(5, 20000);
  for (std::size_t i = 0; i < with_nan.size(); i += 7) with_nan.xyz[i].y() = std::nanf("");
  cropped.preprocess(with_nan, source);
  ASSERT_FALSE(source.empty());
  for (const auto& p : source.points) {
    ASSERT_TRUE(p.allFinite());
    ASSERT_LE(p.norm(), 15.0f + 1e-3f);  // centroids of points inside the ball stay inside
  }
  for (const auto& C : source.covariances) ASSERT_TRUE(C.allFinite());
  EXPECT_TRUE(cropped.align(target, source, Eigen::Isometry3d::Identity()).accepted);

  geometry::PointCloud inconsistent = corridor(3, 10);
  inconsistent.intensity = {1.f};
  EXPECT_THROW(gicp.preprocess(inconsistent, source), std::invalid_argument);
}
