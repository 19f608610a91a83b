#pragma once
// colrio_bench gicp --kdtree: the nearest-neighbour search the registration uses (our
// registration::KdTree) against PCL's KdTreeFLANN and nanoflann, on the bench's own clouds. The
// PCL and nanoflann headers stay in kdtree_compare.cpp.
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace colrio::bench {

/// The trees `--kdtree which` measures ("ours", "pcl", "nanoflann" or "all"). Ours is always
/// among them: the ratios and the neighbour check are against it. Throws std::invalid_argument.
std::vector<std::string> kdtree_selection(const std::string& which);

/// Times each tree's build over `target` and its k-nearest queries (k = 10 and 20, the
/// registration's covariance neighbour counts) with target's own points (the covariance search)
/// and with `queries` (source points near the target: the correspondence search), one thread,
/// medians over `runs` (the trees alternate within each run). Checks that every tree finds the
/// same neighbour distances as ours. Prints a table on stderr and returns the figures.
nlohmann::json compare_kdtrees(const std::vector<Eigen::Vector3f>& target, const std::vector<Eigen::Vector3f>& queries,
                               const std::vector<std::string>& trees, int runs);

}  // namespace colrio::bench
