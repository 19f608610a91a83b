#include "cloud_rate_control.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace colrio::robot {

CloudRateControl::CloudRateControl(CloudRateOptions options) : options_(options), voxel_(options.base_voxel) {
  if (!(options_.base_voxel > 0.0) || !(options_.max_voxel >= options_.base_voxel) ||
      !(options_.smoothing > 0.0 && options_.smoothing <= 1.0))
    throw std::invalid_argument("cloud rate control: 0 < base_voxel <= max_voxel, smoothing in (0, 1]");
}

void CloudRateControl::sent(double t, std::size_t cloud_bytes, double budget_bytes_per_s) {
  if (!std::isfinite(t) || std::isnan(budget_bytes_per_s)) return;
  const double a = options_.smoothing;
  auto mix = [a](double mean, double sample) { return (1.0 - a) * mean + a * sample; };
  const double shrink = voxel_ / options_.base_voxel;
  const double base_cloud = static_cast<double>(cloud_bytes) * shrink * shrink;
  cloud_bytes_ = started_ ? mix(cloud_bytes_, base_cloud) : base_cloud;
  if (started_ && t > last_t_) interval_s_ = interval_s_ > 0.0 ? mix(interval_s_, t - last_t_) : t - last_t_;
  last_t_ = started_ ? std::max(last_t_, t) : t;
  started_ = true;
  if (!(interval_s_ > 0.0) || std::isinf(budget_bytes_per_s)) {  // the rate needs two keyframes
    voxel_ = options_.base_voxel;
    return;
  }
  // Bytes one cloud may take: cloud * (base / voxel)^2 <= budget * interval.
  const double allowed = budget_bytes_per_s * interval_s_;
  if (allowed <= 0.0) {
    voxel_ = options_.max_voxel;
  } else {
    const double v = options_.base_voxel * std::sqrt(std::max(1.0, cloud_bytes_ / allowed));
    voxel_ = std::min(options_.max_voxel, v);
  }
}

}  // namespace colrio::robot
