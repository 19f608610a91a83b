// kd-tree against brute force, thread pool reduction, covariance regularisation.
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>
#include <stdexcept>
#include <vector>

#include <Eigen/Eigenvalues>

#include "colrio/registration/covariance.hpp"
#include "colrio/registration/kdtree.hpp"
#include "colrio/registration/thread_pool.hpp"

using namespace colrio::registration;

namespace {

std::vector<Eigen::Vector3f> random_points(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-10.f, 10.f);
  std::vector<Eigen::Vector3f> pts(n);
  for (auto& p : pts) p = {u(rng), u(rng), 0.1f * u(rng)};  // flat, like a LiDAR scene
  return pts;
}

}  // namespace

TEST(KdTree, KnnMatchesBruteForce) {
  const auto pts = random_points(3000, 1);
  const KdTree tree(pts);
  const auto queries = random_points(200, 2);
  for (int k : {1, 5, 20}) {
    for (float max_sq : {std::numeric_limits<float>::infinity(), 0.25f}) {
      for (const auto& q : queries) {
        std::vector<std::pair<float, int>> brute;
        for (std::size_t i = 0; i < pts.size(); ++i) {
          const float d = (pts[i] - q).squaredNorm();
          if (d < max_sq) brute.emplace_back(d, static_cast<int>(i));
        }
        std::sort(brute.begin(), brute.end());
        int idx[KdTree::kMaxK];
        float d2[KdTree::kMaxK];
        const int found = tree.knn(q, k, idx, d2, max_sq);
        ASSERT_EQ(found, std::min<int>(k, static_cast<int>(brute.size())));
        for (int j = 0; j < found; ++j) {
          EXPECT_FLOAT_EQ(d2[j], brute[static_cast<std::size_t>(j)].first);
          EXPECT_FLOAT_EQ((pts[static_cast<std::size_t>(idx[j])] - q).squaredNorm(), d2[j]);
        }
        int nearest = -1;
        float nd = 0.f;
        ASSERT_EQ(tree.nearest(q, max_sq, &nearest, &nd), !brute.empty());
        if (!brute.empty()) {
          EXPECT_FLOAT_EQ(nd, brute[0].first);
        }
      }
    }
  }
}

TEST(KdTree, EmptyAndDuplicatePoints) {
  KdTree empty(std::vector<Eigen::Vector3f>{});
  int idx[4];
  float d2[4];
  EXPECT_EQ(empty.knn(Eigen::Vector3f::Zero(), 4, idx, d2), 0);
  EXPECT_FALSE(empty.nearest(Eigen::Vector3f::Zero(), 1.f, idx, d2));
  const std::vector<Eigen::Vector3f> same(100, Eigen::Vector3f(1.f, 2.f, 3.f));
  const KdTree tree(same);
  EXPECT_EQ(tree.knn(Eigen::Vector3f(1.f, 2.f, 3.f), 4, idx, d2), 4);
  EXPECT_EQ(d2[3], 0.f);
  EXPECT_THROW(tree.knn(Eigen::Vector3f::Zero(), 0, idx, d2), std::invalid_argument);
  EXPECT_THROW(tree.knn(Eigen::Vector3f::Zero(), KdTree::kMaxK + 1, idx, d2), std::invalid_argument);
}

TEST(ThreadPool, ReductionIsExactAndThreadCountIndependent) {
  std::vector<double> values(10007);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (auto& v : values) v = u(rng) * 1e6;
  std::vector<double> partials;
  double results[3];
  for (int threads : {1, 2, 3}) {
    ThreadPool pool(threads);
    for (int repeat = 0; repeat < 20; ++repeat)  // many runs: wake-ups must never be lost
      results[threads - 1] = parallel_reduce(
          pool, values.size(), 0.0, partials, [&](double& acc, std::size_t i) { acc += values[i]; },
          [](double& total, double part) { total += part; });
  }
  EXPECT_EQ(results[0], results[1]);  // bit-identical: same chunks, same order
  EXPECT_EQ(results[0], results[2]);
  EXPECT_NEAR(results[0], std::accumulate(values.begin(), values.end(), 0.0), 1e-3);
  EXPECT_THROW(ThreadPool(0), std::invalid_argument);
}

TEST(Covariance, PlaneRegularisationKeepsTheNormal) {
  // Points on the plane z = 0.5 x: the normal is (-0.5, 0, 1) normalised.
  std::vector<Eigen::Vector3f> pts;
  for (int i = -10; i <= 10; ++i)
    for (int j = -10; j <= 10; ++j) pts.emplace_back(0.1f * i, 0.1f * j, 0.05f * i);
  const KdTree tree(pts);
  ThreadPool pool(2);
  std::vector<Eigen::Matrix3d> covs;
  estimate_covariances(pts, tree, 20, pool, covs);
  ASSERT_EQ(covs.size(), pts.size());
  const Eigen::Vector3d normal = Eigen::Vector3d(-0.5, 0.0, 1.0).normalized();
  for (const auto& C : covs) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
    EXPECT_NEAR(es.eigenvalues()[0], kPlaneEpsilon, 1e-9);
    EXPECT_NEAR(es.eigenvalues()[1], 1.0, 1e-9);
    EXPECT_NEAR(es.eigenvalues()[2], 1.0, 1e-9);
    EXPECT_NEAR(std::abs(es.eigenvectors().col(0).dot(normal)), 1.0, 1e-6);
  }
  EXPECT_THROW(estimate_covariances(pts, KdTree(random_points(3, 1)), 20, pool, covs), std::invalid_argument);
}
