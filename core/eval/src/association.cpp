#include "colrio/eval/association.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace colrio::eval {

std::string to_string(Matching matching) { return matching == Matching::time ? "time" : "index"; }

Matching parse_matching(const std::string& text) {
  if (text == "time") return Matching::time;
  if (text == "index") return Matching::index;
  throw std::invalid_argument("unknown matching '" + text + "' (expected time or index)");
}

Association associate_by_index(std::size_t gt_size, std::size_t est_size) {
  if (gt_size != est_size) {
    throw std::invalid_argument("matching by index needs trajectories of equal length: ground truth has " +
                                std::to_string(gt_size) + " poses, estimate " + std::to_string(est_size) +
                                " (match by time instead)");
  }
  Association association;
  association.gt.resize(gt_size);
  association.est.resize(gt_size);
  for (std::size_t i = 0; i < gt_size; ++i) association.gt[i] = association.est[i] = i;
  return association;
}

Association associate_by_time(const std::vector<double>& gt_stamps, const std::vector<double>& est_stamps,
                              double max_difference) {
  if (!(max_difference >= 0.0) || !std::isfinite(max_difference)) {
    throw std::invalid_argument("time matching tolerance must be finite and >= 0");
  }
  Association association;
  std::vector<double> best_difference;  // of the pair currently holding association.gt.back()
  for (std::size_t e = 0; e < est_stamps.size(); ++e) {
    const double stamp = est_stamps[e];
    // Nearest ground-truth stamp: the first one not before `stamp`, or the one before it.
    const auto after = std::lower_bound(gt_stamps.begin(), gt_stamps.end(), stamp);
    std::size_t nearest = static_cast<std::size_t>(after - gt_stamps.begin());
    if (after == gt_stamps.end() || (after != gt_stamps.begin() && stamp - *(after - 1) <= *after - stamp)) {
      if (after == gt_stamps.begin()) continue;  // no ground truth at all
      nearest -= 1;
    }
    const double difference = std::abs(gt_stamps[nearest] - stamp);
    if (difference > max_difference) continue;
    // Stamps increase, so a contested ground-truth pose can only be the last one taken.
    if (!association.empty() && association.gt.back() == nearest) {
      if (difference < best_difference.back()) {
        association.est.back() = e;
        best_difference.back() = difference;
      }
      continue;
    }
    association.gt.push_back(nearest);
    association.est.push_back(e);
    best_difference.push_back(difference);
  }
  return association;
}

}  // namespace colrio::eval
