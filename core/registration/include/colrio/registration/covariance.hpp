#pragma once
// Per-point covariances for GICP: the sample covariance of the k nearest neighbours, regularised
// to a plane (eigenvalues replaced by (epsilon, 1, 1), as in Segal et al.'s plane-to-plane GICP),
// so every point is a small disc whose normal is the weakest direction of its neighbourhood.
#include <vector>

#include <Eigen/Core>

#include "colrio/registration/kdtree.hpp"
#include "colrio/registration/thread_pool.hpp"

namespace colrio::registration {

/// Normal-direction variance relative to the in-plane variance of 1.
inline constexpr double kPlaneEpsilon = 1e-3;

/// Plane regularisation of a symmetric sample covariance: same eigenvectors, eigenvalues
/// (kPlaneEpsilon, 1, 1) with the smallest one along the original weakest direction.
Eigen::Matrix3d plane_regularised(const Eigen::Matrix3d& sample_covariance);

/// Covariance of every point of `points` (which `tree` was built on) from its k nearest
/// neighbours, itself included. Points with fewer than 5 neighbours get the identity (no plane).
void estimate_covariances(const std::vector<Eigen::Vector3f>& points, const KdTree& tree, int k,
                          ThreadPool& pool, std::vector<Eigen::Matrix3d>& covariances);

/// Covariance of each of `queries` from its k nearest neighbours among `support` (which `tree`
/// was built on): new points getting their planes from a denser cloud they join, e.g. a
/// keyframe's points from the map around them.
void estimate_covariances(const std::vector<Eigen::Vector3f>& queries, const std::vector<Eigen::Vector3f>& support,
                          const KdTree& tree, int k, ThreadPool& pool, std::vector<Eigen::Matrix3d>& covariances);

}  // namespace colrio::registration
