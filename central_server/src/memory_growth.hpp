#pragma once
// The server's memory cost of a keyframe: the slope of its resident memory over the keyframes it
// has taken, fitted (least squares) to the samples of the second half of the mission's keyframes.
// The first keyframes also fill what does not grow with them (DDS sample pools, allocator arenas,
// thread stacks), which a ratio of the last RSS to the keyframes would charge to each keyframe.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <utility>
#include <vector>

namespace colrio::server {

/// `samples`: (keyframes taken, RSS bytes) in time order. Bytes per keyframe, or nullopt when the
/// second half holds fewer than two distinct keyframe counts.
inline std::optional<double> memory_per_keyframe(const std::vector<std::pair<std::size_t, std::uint64_t>>& samples) {
  if (samples.empty()) return std::nullopt;
  const double half = 0.5 * static_cast<double>(samples.back().first);
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (const auto& [keyframes, rss] : samples) {
    const double x = static_cast<double>(keyframes), y = static_cast<double>(rss);
    if (x < half) continue;
    n += 1;
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
  }
  const double variance = n * sxx - sx * sx;
  if (n < 2 || !(variance > 1e-9 * n * sxx)) return std::nullopt;
  return (n * sxy - sx * sy) / variance;
}

}  // namespace colrio::server
