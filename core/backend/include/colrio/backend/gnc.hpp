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
  /// Calibrate the noise on the known inliers before trusting the rotation barrier of
  /// gnc_tls_rotations. When the information overstates the noise (residuals far below their
  /// chi-square law), the barrier admits measurements that are wrong by many true standard
  /// deviations. With this set, once TLS on the rotation relaxation has converged, the residual
  /// scale s is estimated from the known inliers' rotation residuals (which no outlier can bias:
  /// they are never rejected) and the barrier becomes s times the quantile that every tested factor
  /// passes with `inlier_probability` jointly (noise_calibrated_barrier); binary rounds (one linear
  /// solve each) then run to a fixed point, re-estimating s each round: first from the median with
  /// the ordinary per-factor quantile (robust while accepted outliers still bend the estimate, and
  /// contracting: parking-garage with 50 % outliers goes from s = 0.14 to its clean 1e-7), then from
  /// the largest known residual with the joint quantile (follows a tail heavier than chi-square once
  /// the estimate is clean, and re-admits the true loop closures the first phase cut). The barrier is never raised
  /// above the uncalibrated one, so a calibrated graph is unchanged. gnc_tls's test of the full
  /// residuals stays the chi-square test of the stated information: from the clean start this
  /// gives, it re-admits true loop closures the rotation test dropped, while a calibrated full
  /// barrier would drop the heavy tail of true loop closures (parking-garage: +3 to 5 % chi2).
  /// Off by default: it assumes the known inliers are as noisy as the graduated factors (true of a
  /// g2o file's odometry and loop closures; not necessarily of an on-line multi-robot graph).
  bool calibrate_noise_scale = false;
};

struct GncSummary {
  int outer_iterations = 0;
  int lm_iterations = 0;  ///< over all solves
  int tls_rounds = 0;     ///< final binary re-weighting rounds that changed a weight
  std::vector<FactorId> outliers;  ///< graduated factors that ended with weight 0
  double final_cost = 0.0;         ///< weighted chi2 at the end
  double noise_scale = 1.0;  ///< robust_optimize: s of the calibrated rotation barrier (1 without calibration)
};

/// Runs GNC-TLS from the graph's current poses and leaves binary weights (0 or 1) and the poses of
/// the final solve over the inliers in the graph.
GncSummary gnc_tls(PoseGraph& graph, const GncOptions& options = {});

/// gnc_tls on the graph with its odometry chains thinned to every `stride`-th pose (coarse_graph.hpp),
/// then the original graph from the expanded solution: solved with those weights, and binary TLS
/// rounds (full solves) to a fixed point. The graduated run costs factorisations of a much smaller
/// system; the summary's outer iterations are the coarse run's, its LM iterations both.
GncSummary gnc_tls_coarse(PoseGraph& graph, const GncOptions& options, int stride);

/// GNC-TLS on the chordal rotation relaxation alone: each step is one sparse linear solve (no LM),
/// the residual of a between factor is e_rot' Omega_RR e_rot with the chi-square(3) barrier. As
/// the relaxation is convex, its least-squares start is global, and rotations separate random
/// loop closures from true ones cheaply before any full solve. Leaves binary weights on the
/// graduated between factors (known inliers keep 1); poses are not changed. Returns the number of
/// factors weighted zero; `noise_scale`, if given, receives the calibrated s (1 without calibration).
std::size_t gnc_tls_rotations(PoseGraph& graph, const GncOptions& options = {}, double* noise_scale = nullptr);

/// The batch robust pipeline: gnc_tls_rotations, chordal initialisation over the factors it kept,
/// then gnc_tls warm-started from there (every graduated factor re-weighted from its full residual,
/// so a wrongly rejected one can come back). Leaves binary weights and the final poses.
GncSummary robust_optimize(PoseGraph& graph, const GncOptions& options = {});

/// Which statistic of the known inliers' squared distances sets the noise scale s: the median
/// (matched to the chi-square median: robust while the estimate is still bent by outliers, but
/// blind to a tail heavier than chi-square), or the largest of n (matched to the chi-square
/// quantile n / (n + 1), where the largest of n samples is expected: follows a heavy tail, valid once
/// the estimate is clean; a bad known inlier only loosens the barrier).
enum class NoiseStatistic { median, largest };

/// The barrier on squared Mahalanobis distances of dimension `dof` after calibrating the noise on
/// the squared distances `known_r2` of known inliers: min(uncalibrated, s * chi_square_quantile(1 -
/// (1 - inlier_probability) / tested, dof)), the barrier that all `tested` inliers pass together
/// with `inlier_probability` if their residuals follow s times the chi-square law. Returns
/// `uncalibrated` when there are too few known inliers to reach the tail (fewer than
/// 1 / (1 - inlier_probability)) or nothing is tested. `scale`, if given, receives s (1 when not
/// calibrated).
double noise_calibrated_barrier(const std::vector<double>& known_r2, std::size_t tested, int dof,
                                double inlier_probability, double uncalibrated, NoiseStatistic statistic,
                                double* scale = nullptr);

/// The TLS weight of a factor with squared Mahalanobis distance r2, barrier c2, at parameter mu.
double tls_weight(double r2, double c2, double mu);

}  // namespace colrio::backend
