#pragma once
// Graduated non-convexity with a truncated-least-squares loss (Yang, Antonante, Tzoumas, Carlone,
// "Graduated Non-Convexity for Robust Spatial Perception", RA-L 2020) over Levenberg-Marquardt.
// Known inliers keep weight 1; every other factor is graduated from the least-squares solution
// (mu small: nearly convex) to TLS (mu large: weights 0 or 1). Weights are written to the graph by
// factor id.
#include <vector>

#include "colrio/backend/levenberg_marquardt.hpp"
#include "colrio/backend/pose_graph.hpp"

namespace colrio::backend {

struct GncOptions {
  /// A factor is an inlier when its squared Mahalanobis distance is below the chi-square quantile
  /// of this probability for its dimension (6 for poses, 1 for ranges).
  double inlier_probability = 0.99;
  double mu_step = 1.4;           ///< mu grows by this factor per outer iteration (the paper's value)
  int max_outer_iterations = 100;
  int inner_iterations = 10;      ///< LM iterations per outer iteration, warm started
  int max_tls_rounds = 20;        ///< final binary TLS re-weighting rounds (full solves)
  LevenbergMarquardtOptions lm;   ///< for the initial least-squares and the final inlier solves
  /// Start from the graph's current weights (e.g. after a consistency pre-filter) instead of all
  /// ones: the first solve uses them and mu0 comes from the factors weighted above zero, so factors
  /// pre-rejected with large residuals start at weight zero and add no fill-in. Every graduated
  /// factor, pre-rejected or not, is re-weighted from its residual at each step.
  bool warm_start = false;
};

struct GncSummary {
  int outer_iterations = 0;
  int lm_iterations = 0;  ///< over all solves
  int tls_rounds = 0;     ///< final binary re-weighting rounds that changed a weight
  std::vector<FactorId> outliers;  ///< graduated factors that ended with weight 0
  double final_cost = 0.0;         ///< weighted chi2 at the end
};

/// Runs GNC-TLS from the graph's current poses and leaves binary weights (0 or 1) and the poses of
/// the final solve over the inliers in the graph.
GncSummary gnc_tls(PoseGraph& graph, const GncOptions& options = {});

/// gnc_tls on the graph with its odometry chains thinned to every `stride`-th pose (coarse_graph.hpp),
/// then the original graph from the expanded solution: solved with those weights, and binary TLS
/// rounds (full solves) to a fixed point. The graduated run costs factorisations of a much smaller
/// system; the summary's outer iterations are the coarse run's, its LM iterations both.
GncSummary gnc_tls_coarse(PoseGraph& graph, const GncOptions& options, int stride);

/// The TLS weight of a factor with squared Mahalanobis distance r2, barrier c2, at parameter mu.
double tls_weight(double r2, double c2, double mu);

}  // namespace colrio::backend
