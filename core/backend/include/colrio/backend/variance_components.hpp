#pragma once
// Variance-component estimation (Helmert; Förstner 1979): how far each class of factor's stated
// information is from the noise its residuals show, judged from a solved graph.
//
// For a group g of factors, E[sum of w e' Omega e] = sigma_g^2 r_g at the least-squares solution,
// where r_g = sum of w dim - tr(H^-1 H_g) is the group's redundancy (the share of its
// measurements that the other factors check) and H = sum over groups of H_g is the graph's
// information at the solution (Gauss-Newton, GNC weights w included). sigma_g^2 = chi2_g / r_g
// is the factor by which the group's covariance is stated too small (above 1) or too large
// (below 1). Scaling each group's information by 1 / sigma_g^2 and solving again, a few times,
// converges to the weights the residuals support.
//
// tr(H^-1 H_g) is estimated stochastically (Hutchinson) in the group's residual space: with W_g
// its whitened Jacobian (W_g' W_g = H_g), tr(H^-1 H_g) = E[u' H^-1 u] for u = W_g' z and random
// signs z. One factorisation of H, then one solve per probe and group; the relative error of
// the trace falls as 1 / sqrt(probes * trace).
#include <cstdint>
#include <functional>
#include <vector>

#include "colrio/backend/pose_graph.hpp"

namespace colrio::backend {

struct VarianceComponent {
  std::size_t factors = 0;  ///< of positive weight
  double chi2 = 0.0;        ///< sum of w e' Omega e at the current estimate
  double redundancy = 0.0;  ///< sum of w dim - tr(H^-1 H_g)
  /// chi2 / redundancy; 1 with no redundancy (nothing checks the group, nothing to estimate).
  double variance_factor() const { return redundancy > 0.0 ? chi2 / redundancy : 1.0; }
};

struct VarianceComponentOptions {
  int probes = 64;  ///< random sign vectors; the trace's relative error falls as 1 / sqrt(probes)
  std::uint64_t seed = 1;
};

/// `group_of` maps a factor to its group in [0, groups), or to -1 for factors whose information
/// is taken as given (priors, the gauge): those shape H but get no estimate. Factors of zero
/// weight are left out. The gauge is the graph's fixed poses, or the smallest key if none is fixed
/// and there is no prior factor (as in LevenbergMarquardt). Throws std::runtime_error when H is
/// singular (a pose not tied to the gauge), std::out_of_range for a group outside [-1, groups),
/// std::invalid_argument for groups < 0 or probes < 1.
std::vector<VarianceComponent> estimate_variance_components(const PoseGraph& graph,
                                                            const std::function<int(FactorId)>& group_of, int groups,
                                                            const VarianceComponentOptions& options = {});

}  // namespace colrio::backend
