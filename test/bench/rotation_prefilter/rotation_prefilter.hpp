#pragma once
// GNC-TLS on the chordal rotation relaxation alone, a pre-filter that `colrio_bench pgo
// --rotation-prefilter` runs before the server's robust solve, to compare against it on graphs
// with random outliers. The server does not run it: its graphs grow with its own decisions, while
// this filter pays off from a cold start with many random loop closures.
//
// Each step is one sparse linear solve (no LM): the residual of a between factor is
// e_rot' Omega_RR e_rot with the chi-square(3) barrier. The relaxation is convex, so its
// least-squares start is global, and rotations separate random loop closures from true ones
// before any full solve.
#include <cstddef>
#include <vector>

#include "colrio/backend/pose_graph.hpp"

namespace colrio::bench {

struct RotationPrefilterOptions {
  double inlier_probability = 0.99;  ///< chi-square(3) quantile of the rotation barrier
  double mu_step = 1.4;              ///< GNC's mu grows by this factor per outer iteration
  int max_outer_iterations = 100;
  int max_rounds = 20;  ///< binary rounds of the calibrated barrier, per statistic
  /// Calibrate the noise on the known inliers before trusting the barrier. When the information
  /// overstates the noise (residuals far below their chi-square law), the barrier admits
  /// measurements that are wrong by many true standard deviations. With this set, once TLS has
  /// converged, the residual scale s is estimated from the known inliers' rotation residuals
  /// (which no outlier can bias: they are never rejected) and the barrier becomes s times the
  /// quantile that every tested factor passes with `inlier_probability` jointly; binary rounds then
  /// run to a fixed point, first with the median and the ordinary per-factor quantile (robust while
  /// accepted outliers still bend the estimate, and contracting), then with the largest residual and
  /// the joint quantile (follows a tail heavier than chi-square once the estimate is clean). The
  /// barrier is never raised above the uncalibrated one. It assumes the known inliers' residuals are
  /// as large as the graduated factors' (true of the published g2o files, whose information
  /// overstates all noise alike). Where the information is right, it can lower the barrier below
  /// true loop closures: an odometry chain fits its own edges more closely than the loops that
  /// absorb its drift (rotation_prefilter_test, ThenGncFindsEveryOutlierFromTheDriftedOdometry).
  bool calibrate_noise_scale = true;
};

struct RotationPrefilterResult {
  std::size_t rejected = 0;  ///< graduated between factors weighted zero
  double noise_scale = 1.0;  ///< the calibrated s (1 without calibration)
};

/// Leaves binary weights on the graduated between factors (known inliers keep 1); poses are not
/// changed.
RotationPrefilterResult rotation_prefilter(backend::PoseGraph& graph, const RotationPrefilterOptions& options = {});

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

}  // namespace colrio::bench
