#include "colrio/eval/rpe.hpp"

#include <cmath>
#include <stdexcept>

namespace colrio::eval {

std::string to_string(DeltaUnit unit) { return unit == DeltaUnit::frames ? "frames" : "m"; }

DeltaUnit parse_delta_unit(const std::string& text) {
  if (text == "frames" || text == "f") return DeltaUnit::frames;
  if (text == "m" || text == "metres" || text == "meters") return DeltaUnit::metres;
  throw std::invalid_argument("unknown RPE delta unit '" + text + "' (expected frames or m)");
}

std::vector<std::pair<std::size_t, std::size_t>> rpe_pairs(const std::vector<Eigen::Isometry3d>& gt,
                                                           const RpeOptions& options) {
  if (!(options.delta > 0.0) || !std::isfinite(options.delta)) {
    throw std::invalid_argument("RPE delta must be positive and finite");
  }
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  const std::size_t n = gt.size();
  if (options.unit == DeltaUnit::frames) {
    if (options.delta != std::floor(options.delta)) {
      throw std::invalid_argument("RPE delta in frames must be a whole number");
    }
    const auto step = static_cast<std::size_t>(options.delta);
    const std::size_t stride = options.all_pairs ? 1 : step;
    for (std::size_t i = 0; i + step < n; i += stride) pairs.emplace_back(i, i + step);
    return pairs;
  }
  const std::vector<double> distance = travelled_distances(gt);
  std::size_t j = 0;  // distance is non-decreasing, so the end of a step never moves back
  for (std::size_t i = 0; i < n;) {
    if (j < i + 1) j = i + 1;
    while (j < n && distance[j] - distance[i] < options.delta) ++j;
    if (j >= n) break;
    pairs.emplace_back(i, j);
    i = options.all_pairs ? i + 1 : j;
  }
  return pairs;
}

RelativeErrors relative_pose_errors(const PosePairs& pairs, const RpeOptions& options) {
  RelativeErrors result;
  result.pairs = rpe_pairs(pairs.gt, options);
  result.translation.reserve(result.pairs.size());
  result.rotation_deg.reserve(result.pairs.size());
  for (const auto& [i, j] : result.pairs) {
    const Eigen::Isometry3d gt_motion = pairs.gt[i].inverse(Eigen::Isometry) * pairs.gt[j];
    const Eigen::Isometry3d est_motion = pairs.est[i].inverse(Eigen::Isometry) * pairs.est[j];
    const Eigen::Isometry3d error = gt_motion.inverse(Eigen::Isometry) * est_motion;
    result.translation.push_back(error.translation().norm());
    result.rotation_deg.push_back(rotation_angle(error.linear()) * (180.0 / EIGEN_PI));
  }
  return result;
}

}  // namespace colrio::eval
