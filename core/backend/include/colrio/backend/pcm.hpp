#pragma once
// Pairwise consistency maximisation (Mangelson et al., ICRA 2018) over loop closures that join
// poses of one odometry chain. Two loops k = (a, b), l = (c, d) are consistent when the cycle
// Z_ab, odometry b -> d, Z_dc, odometry c -> a is the identity within its covariance. With the
// odometry-composed poses P, each loop's world-frame discrepancy W_k = P_a Z_ab P_b^-1 gives the
// cycle as P_a^-1 W_k W_l^-1 P_a, so a pair costs one composition; the cycle covariance is the two
// loops' covariances plus the odometry covariance accumulated along a..c and b..d (first order,
// world-frame left perturbations, from running sums along the chain). The consistent set is the
// maximum clique of the consistency graph: exact for small sets, greedy for large ones.
#include <cstdint>
#include <vector>

#include "colrio/backend/pose_graph.hpp"

namespace colrio::backend {

struct PcmOptions {
  double probability = 0.99;         ///< gate: squared Mahalanobis below the chi-square(6) quantile
  std::size_t exact_max_size = 64;   ///< exact maximum clique up to this many candidates
  int greedy_starts = 16;            ///< greedy cliques grown from this many highest-degree vertices
};

/// The loops in `candidates` (between factors whose ends are both in `chain`) that form the largest
/// pairwise-consistent set. `chain` lists poses in odometry order; consecutive ones must be joined
/// by a between factor (either direction), whose measurements and information define the
/// odometry. Throws std::invalid_argument when a link or a candidate's end is missing.
std::vector<FactorId> pcm_consistent_set(const PoseGraph& graph, const std::vector<Key>& chain,
                                         const std::vector<FactorId>& candidates, const PcmOptions& options = {});

/// The single-loop version of the same test: the loops whose cycle with the odometry between their
/// ends (W = identity) passes the chi-square(6) gate at `probability`, with the odometry
/// covariance accumulated along the chain. Cheap (linear), and calibrated for inliers whatever the
/// drift; it cannot reject an outlier whose odometry path is long enough to explain it.
std::vector<FactorId> odometry_consistent(const PoseGraph& graph, const std::vector<Key>& chain,
                                          const std::vector<FactorId>& candidates, double probability = 0.99);

/// Maximum clique of an undirected graph given as adjacency lists (vertices 0..n-1). Exact
/// (branch and bound with a greedy-colouring bound) when `exact`, otherwise greedy from the
/// `greedy_starts` highest-degree vertices. Returned vertices in increasing order.
std::vector<std::size_t> maximum_clique(const std::vector<std::vector<std::size_t>>& adjacency, bool exact,
                                        int greedy_starts = 16);

}  // namespace colrio::backend
