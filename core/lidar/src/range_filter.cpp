#include "colrio/lidar/range_filter.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace colrio::lidar {

geometry::PointCloud crop_range(const geometry::PointCloud& in, double min_range, double max_range) {
  if (!(min_range >= 0.0) || !(max_range >= min_range))
    throw std::invalid_argument("crop_range: need 0 <= min_range <= max_range, got " +
                                std::to_string(min_range) + " and " + std::to_string(max_range));
  if (!in.consistent()) throw std::invalid_argument("crop_range: channels have different lengths");
  const double min_sq = min_range * min_range, max_sq = max_range * max_range;
  geometry::PointCloud out;
  out.reserve(in.size(), in.has_intensity(), in.has_time(), in.has_ring());
  for (std::size_t i = 0; i < in.size(); ++i) {
    const double sq = in.xyz[i].cast<double>().squaredNorm();
    if (!std::isfinite(sq) || sq < min_sq || sq > max_sq) continue;
    out.xyz.push_back(in.xyz[i]);
    if (in.has_intensity()) out.intensity.push_back(in.intensity[i]);
    if (in.has_time()) out.time.push_back(in.time[i]);
    if (in.has_ring()) out.ring.push_back(in.ring[i]);
  }
  return out;
}

}  // namespace colrio::lidar
