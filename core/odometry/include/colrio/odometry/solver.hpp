#pragma once
// Nonlinear least squares over a FactorGraph (Levenberg-Marquardt in Ceres, hidden in solver.cpp).
// Every state is one parameter block (quaternion, position, velocity, biases) on a manifold whose
// tangent is keyframe_state.hpp's; the factors' tangent Jacobians are mapped to it exactly.
#include <string>

#include "colrio/odometry/factor_graph.hpp"

namespace colrio::odometry {

struct SolverOptions {
  int max_iterations = 20;
  double function_tolerance = 1e-8;  // relative cost decrease
  double gradient_tolerance = 1e-10;
  double parameter_tolerance = 1e-8;
  int threads = 1;
};

struct SolveSummary {
  bool usable = false;  ///< the solver ended with a solution (converged or out of iterations)
  int iterations = 0;
  double initial_cost = 0.0, final_cost = 0.0;
  std::string message;
};

/// Optimises the graph's states in place. An empty graph is a no-op with usable = true.
SolveSummary solve(FactorGraph& graph, const SolverOptions& options = {});

}  // namespace colrio::odometry
