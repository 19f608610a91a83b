#pragma once
// Marginalisation by Schur complement. The factors touching the state to remove are linearised
// at the current estimate (whitened residuals, robust losses applied as IRLS weights rho'(s)),
// giving a Gaussian in the tangent of that state and of the states they connect (the separator):
//   1/2 |r + J d|^2  ->  H = J^T J, b = J^T r.
// Eliminating the removed block leaves H' = H_ss - H_sm H_mm^-1 H_ms, b' = b_s - H_sm H_mm^-1 b_m,
// stored as a MarginalPrior (factors.hpp) with J' = D^1/2 V^T and r0 = D^-1/2 V^T b' from the
// eigen-decomposition H' = V D V^T (directions with no information are dropped). This is the
// exact marginal of the linearised problem.
#include <cstddef>

#include "colrio/odometry/factor_graph.hpp"

namespace colrio::odometry {

struct MarginalizationResult {
  std::size_t factors_folded = 0;  ///< factors that touched the removed state
  std::size_t separator = 0;       ///< states the new prior connects
  int prior_rank = 0;              ///< rows of the new prior
};

/// Removes `key` and its factors from the graph and adds their MarginalPrior ("marginal_prior")
/// on the separator. Throws std::out_of_range for an unknown key.
MarginalizationResult marginalize(FactorGraph& graph, Key key);

}  // namespace colrio::odometry
