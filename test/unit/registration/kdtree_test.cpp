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

TEST(KdTree, UnorderedKnnFindsTheSameSet) {
  const auto pts = random_points(3000, 4);
  const KdTree tree(pts);
  for (int k : {1, 5, 20, KdTree::kMaxK}) {
    for (float max_sq : {std::numeric_limits<float>::infinity(), 0.25f}) {
      for (const auto& q : random_points(100, 5)) {
        int idx[KdTree::kMaxK], unordered_idx[KdTree::kMaxK];
        float d2[KdTree::kMaxK], unordered_d2[KdTree::kMaxK];
        const int found = tree.knn(q, k, idx, d2, max_sq);
        ASSERT_EQ(tree.knn_unordered(q, k, unordered_idx, unordered_d2, max_sq), found);
        std::vector<int> sorted(idx, idx + found), unordered(unordered_idx, unordered_idx + found);
        std::sort(sorted.begin(), sorted.end());
        std::sort(unordered.begin(), unordered.end());
        EXPECT_EQ(unordered, sorted);
        for (int j = 0; j < found; ++j)
          EXPECT_FLOAT_EQ((pts[static_cast<std::size_t>(unordered_idx[j])] - q).squaredNorm(), unordered_d2[j]);
      }
    }
  }
}

TEST(KdTree, ParallelBuildGivesTheSameTree) {
  for (std::size_t n : {std::size_t{5}, std::size_t{100}, std::size_t{5001}}) {
    const auto pts = random_points(n, 6);
    const KdTree serial(pts);
    for (int threads : {2, 3}) {
      ThreadPool pool(threads);
      KdTree parallel;
      parallel.build(pts, pool);
      EXPECT_EQ(parallel.leaf_order(), serial.leaf_order());
      for (const auto& q : random_points(50, 7)) {
        int a[8], b[8];
        float da[8], db[8];
        const int found = serial.knn(q, 8, a, da);
        ASSERT_EQ(parallel.knn(q, 8, b, db), found);
        for (int j = 0; j < found; ++j) {
          EXPECT_EQ(a[j], b[j]);
          EXPECT_EQ(da[j], db[j]);
        }
      }
    }
  }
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

TEST(Covariance, MatchesBruteForceNeighbours) {
  // The search is bounded by the previous query's neighbours and returns them unordered; the
  // covariances must still be those of the exact k nearest.
  const auto pts = random_points(1500, 8);
  const KdTree tree(pts);
  ThreadPool pool(2);
  std::vector<Eigen::Matrix3d> covs;
  const int k = 20;
  estimate_covariances(pts, tree, k, pool, covs);
  ASSERT_EQ(covs.size(), pts.size());
  for (std::size_t i = 0; i < pts.size(); i += 7) {
    std::vector<std::pair<float, std::size_t>> brute;
    for (std::size_t j = 0; j < pts.size(); ++j) brute.emplace_back((pts[j] - pts[i]).squaredNorm(), j);
    std::partial_sort(brute.begin(), brute.begin() + k, brute.end());
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (int j = 0; j < k; ++j) mean += pts[brute[static_cast<std::size_t>(j)].second].cast<double>();
    mean /= k;
    Eigen::Matrix3d sample = Eigen::Matrix3d::Zero();
    for (int j = 0; j < k; ++j) {
      const Eigen::Vector3d d = pts[brute[static_cast<std::size_t>(j)].second].cast<double>() - mean;
      sample += d * d.transpose();
    }
    EXPECT_LT((covs[i] - plane_regularised(sample / k)).norm(), 1e-6) << "point " << i;
  }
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
