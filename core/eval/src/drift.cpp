#include "colrio/eval/drift.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace colrio::eval {

Drift segment_drift(const PosePairs& pairs, const DriftOptions& options) {
  if (options.step == 0) throw std::invalid_argument("drift: step must be at least 1");
  for (double length : options.segment_lengths) {
    if (!(length > 0.0) || !std::isfinite(length)) {
      throw std::invalid_argument("drift: segment lengths must be positive and finite");
    }
  }
  const std::vector<double> distance = travelled_distances(pairs.gt);
  const std::size_t n = pairs.size();
  double translation_sum = 0.0;
  double rotation_sum = 0.0;
  Drift drift;
  for (std::size_t first = 0; first < n; first += options.step) {
    for (double length : options.segment_lengths) {
      // The devkit's lastFrameFromSegmentLength: the first pose strictly more than L further on.
      const auto beyond = std::upper_bound(distance.begin() + static_cast<std::ptrdiff_t>(first), distance.end(),
                                           distance[first] + length);
      const auto last = static_cast<std::size_t>(beyond - distance.begin());
      if (last >= n) continue;
      const Eigen::Isometry3d gt_motion = pairs.gt[first].inverse(Eigen::Isometry) * pairs.gt[last];
      const Eigen::Isometry3d est_motion = pairs.est[first].inverse(Eigen::Isometry) * pairs.est[last];
      const Eigen::Isometry3d error = est_motion.inverse(Eigen::Isometry) * gt_motion;
      translation_sum += error.translation().norm() / length;
      rotation_sum += rotation_angle(error.linear()) / length;
      ++drift.segments;
    }
  }
  if (drift.segments > 0) {
    const double count = static_cast<double>(drift.segments);
    drift.translation_percent = 100.0 * translation_sum / count;
    drift.rotation_deg_per_m = rotation_sum / count * (180.0 / EIGEN_PI);
  }
  return drift;
}

}  // namespace colrio::eval
