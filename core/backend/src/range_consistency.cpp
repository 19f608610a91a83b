#include "colrio/backend/range_consistency.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/QR>

#include "colrio/backend/chi_square.hpp"

namespace colrio::backend {

void RangeConsistency::add(const MapperRange& range, std::vector<MapperRange>& passed, MapperCounters& counters) {
  if (!(settings_.window_s > 0.0)) {
    passed.push_back(range);
    return;
  }
  const Pair pair = std::minmax(range.robot, range.peer);
  const auto window = static_cast<long long>(std::floor(range.stamp / settings_.window_s));
  const auto released = released_.find(pair);
  if (released != released_.end() && window < released->second) {  // its window was tested without it
    ++counters.ranges_untested;
    passed.push_back(range);
    return;
  }
  windows_[{pair.first, pair.second, window}].push_back(range);
  passed_by(range.robot, range.peer, range.stamp, passed, counters);
}

void RangeConsistency::passed_by(std::uint16_t robot, std::uint16_t peer, double stamp,
                                 std::vector<MapperRange>& passed, MapperCounters& counters) {
  if (!(settings_.window_s > 0.0)) return;
  double& newest = newest_.try_emplace({robot, peer}, stamp).first->second;
  newest = std::max(newest, stamp);
  double& clock = clock_.try_emplace(robot, stamp).first->second;
  clock = std::max(clock, stamp);
  release(std::minmax(robot, peer), passed, counters);
}

void RangeConsistency::advance(std::uint16_t robot, double stamp, std::vector<MapperRange>& passed,
                               MapperCounters& counters) {
  if (!(settings_.window_s > 0.0)) return;
  double& clock = clock_.try_emplace(robot, stamp).first->second;
  clock = std::max(clock, stamp);
  std::vector<Pair> pairs;
  for (const auto& [key, ranges] : windows_) {
    const Pair pair{std::get<0>(key), std::get<1>(key)};
    if ((pair.first == robot || pair.second == robot) && (pairs.empty() || pairs.back() != pair)) pairs.push_back(pair);
  }
  for (const Pair& pair : pairs) release(pair, passed, counters);
}

void RangeConsistency::flush(std::vector<MapperRange>& passed, MapperCounters& counters) {
  for (const auto& [key, ranges] : windows_) {
    test(ranges, passed, counters);
    long long& released = released_[{std::get<0>(key), std::get<1>(key)}];
    released = std::max(released, std::get<2>(key) + 1);
  }
  windows_.clear();
}

void RangeConsistency::release(Pair pair, std::vector<MapperRange>& passed, MapperCounters& counters) {
  // Each robot's ranges come in time order, so a window is complete once both directions have
  // passed it, or once either robot's data has passed it by max_wait_s (a radio that measures
  // nothing, a robot out of range).
  const auto window_of = [&](double t) {
    return std::isfinite(t) ? static_cast<long long>(std::floor(t / settings_.window_s))
                            : std::numeric_limits<long long>::min();
  };
  double slowest = std::numeric_limits<double>::infinity(), latest = -slowest;
  for (const Pair& direction : {pair, Pair{pair.second, pair.first}}) {
    const auto it = newest_.find(direction);
    slowest = std::min(slowest, it != newest_.end() ? it->second : -std::numeric_limits<double>::infinity());
    if (const auto c = clock_.find(direction.first); c != clock_.end()) latest = std::max(latest, c->second);
  }
  const long long end = std::max(window_of(slowest), window_of(latest - settings_.max_wait_s));
  auto it = windows_.lower_bound({pair.first, pair.second, std::numeric_limits<long long>::min()});
  while (it != windows_.end() && std::get<0>(it->first) == pair.first && std::get<1>(it->first) == pair.second &&
         std::get<2>(it->first) < end) {
    test(it->second, passed, counters);
    it = windows_.erase(it);
  }
  long long& released = released_.try_emplace(pair, end).first->second;
  released = std::max(released, end);
}

void RangeConsistency::test(const std::vector<MapperRange>& ranges, std::vector<MapperRange>& passed,
                            MapperCounters& counters) const {
  if (ranges.size() < settings_.min_ranges) {
    counters.ranges_untested += ranges.size();
  } else if (!consistent(ranges)) {
    counters.ranges_inconsistent += ranges.size();
    return;
  }
  passed.insert(passed.end(), ranges.begin(), ranges.end());
}

bool RangeConsistency::consistent(const std::vector<MapperRange>& ranges) const {
  const Eigen::Index n = static_cast<Eigen::Index>(ranges.size());
  if (ranges.size() < settings_.min_ranges) return true;
  const std::uint16_t first = ranges.front().robot;
  const bool both = std::any_of(ranges.begin(), ranges.end(), [&](const MapperRange& r) { return r.robot != first; });
  // distance = a + b (t - t0) [+ c for the other direction]
  const Eigen::Index params = both ? 3 : 2;
  if (n <= params) return true;
  Eigen::MatrixXd A(n, params);
  Eigen::VectorXd d(n);
  const double t0 = ranges.front().stamp;
  for (Eigen::Index i = 0; i < n; ++i) {
    const MapperRange& r = ranges[static_cast<std::size_t>(i)];
    A(i, 0) = 1.0;
    A(i, 1) = r.stamp - t0;
    if (both) A(i, 2) = r.robot == first ? 0.0 : 1.0;
    d(i) = r.distance;
  }
  const Eigen::VectorXd x = A.colPivHouseholderQr().solve(d);
  const double chi2 = (A * x - d).squaredNorm() / (settings_.sigma_m * settings_.sigma_m);
  return chi2 <= chi_square_quantile(settings_.probability, static_cast<int>(n - params));
}

}  // namespace colrio::backend
