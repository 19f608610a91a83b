#include "colrio/registration/covariance.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <Eigen/Eigenvalues>

namespace colrio::registration {

Eigen::Matrix3d plane_regularised(const Eigen::Matrix3d& sample_covariance) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver;
  solver.computeDirect(sample_covariance);  // eigenvalues ascending
  const Eigen::Matrix3d& U = solver.eigenvectors();
  const Eigen::Vector3d values(kPlaneEpsilon, 1.0, 1.0);
  return U * values.asDiagonal() * U.transpose();
}

namespace {
// Covariances of queries[order[o]] from their k nearest among `support`. Any order is correct; in
// a spatially coherent one each query is a neighbour of the previous one, whose k neighbours
// then bound this search: q's k-th nearest is no farther than the farthest of them.
void covariances_in_order(const std::vector<Eigen::Vector3f>& queries, const std::vector<Eigen::Vector3f>& support,
                          const KdTree& tree, int k, ThreadPool& pool, const std::int32_t* order,
                          std::vector<Eigen::Matrix3d>& covariances) {
  if (k < 3 || k > KdTree::kMaxK)
    throw std::invalid_argument("estimate_covariances: k must be in 3.." + std::to_string(KdTree::kMaxK));
  if (tree.size() != support.size())
    throw std::invalid_argument("estimate_covariances: tree was built on a different cloud");
  covariances.resize(queries.size());
  const std::size_t n = queries.size();
  const int chunks = static_cast<int>((n + kChunkSize - 1) / kChunkSize);
  pool.run(chunks, [&](int chunk) {
    int idx[KdTree::kMaxK];
    float d2[KdTree::kMaxK];
    bool have_previous = false;
    const std::size_t end = std::min(n, (static_cast<std::size_t>(chunk) + 1) * kChunkSize);
    for (std::size_t o = static_cast<std::size_t>(chunk) * kChunkSize; o < end; ++o) {
      const auto i = order ? static_cast<std::size_t>(order[o]) : o;
      const Eigen::Vector3f& q = queries[i];
      float bound = std::numeric_limits<float>::infinity();
      if (have_previous) {
        // The previous query's k neighbours are k points, so the farthest of them from q
        // bounds q's k-th nearest distance.
        float farthest = 0.f;
        for (int j = 0; j < k; ++j)
          farthest = std::max(farthest, (support[static_cast<std::size_t>(idx[j])] - q).squaredNorm());
        bound = farthest * (1.f + 1e-5f) + 1e-12f;  // margin for rounding: the bound must hold
      }
      const int found = tree.knn_unordered(q, k, idx, d2, bound);
      have_previous = found == k;
      if (found < 5) {
        covariances[i].setIdentity();
        continue;
      }
      // Moments about the query point keep the sums small (no cancellation far from the origin).
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      Eigen::Matrix3d outer = Eigen::Matrix3d::Zero();
      for (int j = 0; j < found; ++j) {
        const Eigen::Vector3d d = (support[static_cast<std::size_t>(idx[j])] - q).cast<double>();
        sum += d;
        outer.noalias() += d * d.transpose();
      }
      const Eigen::Vector3d mean = sum / found;
      covariances[i] = plane_regularised(outer / found - mean * mean.transpose());
    }
  });
}
}  // namespace

void estimate_covariances(const std::vector<Eigen::Vector3f>& points, const KdTree& tree, int k,
                          ThreadPool& pool, std::vector<Eigen::Matrix3d>& covariances) {
  if (tree.size() != points.size())
    throw std::invalid_argument("estimate_covariances: tree was built on a different cloud");
  covariances_in_order(points, points, tree, k, pool, tree.leaf_order().data(), covariances);
}

void estimate_covariances(const std::vector<Eigen::Vector3f>& queries, const std::vector<Eigen::Vector3f>& support,
                          const KdTree& tree, int k, ThreadPool& pool, std::vector<Eigen::Matrix3d>& covariances) {
  covariances_in_order(queries, support, tree, k, pool, nullptr, covariances);
}

}  // namespace colrio::registration
