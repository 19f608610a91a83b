#pragma once
// Odometry drift as the KITTI odometry benchmark measures it (Geiger et al., devkit evaluate_odometry):
// for every start pose (every `step`-th pose) and every segment length L, take the first pose more
// than L metres of ground-truth travel later; the error of the estimated motion over that segment,
//   E = (est_first^-1 est_last)^-1 (gt_first^-1 gt_last),
// gives a translational error |t_E| / L and a rotational error angle(E) / L. The drift is the mean
// over all segments of all lengths. It needs no alignment and does not grow with the length of the
// run, so it compares odometry front ends across datasets. KITTI uses lengths 100, 200, ..., 800 m;
// the default here is the 100 m segment alone, which short missions still contain.
#include "colrio/eval/pose_pairs.hpp"

#include <cstddef>
#include <limits>
#include <vector>

namespace colrio::eval {

struct DriftOptions {
  std::vector<double> segment_lengths{100.0};  ///< metres
  std::size_t step = 10;                       ///< start a segment at every step-th pose (KITTI: 10)
};

struct Drift {
  double translation_percent = std::numeric_limits<double>::quiet_NaN();  ///< 100 * mean |t_E| / L
  double rotation_deg_per_m = std::numeric_limits<double>::quiet_NaN();   ///< mean angle(E) / L
  std::size_t segments = 0;  ///< 0 (and NaN figures) when the run is shorter than every length
};

/// Throws std::invalid_argument for step 0 or a non-positive segment length.
Drift segment_drift(const PosePairs& pairs, const DriftOptions& options = {});

}  // namespace colrio::eval
