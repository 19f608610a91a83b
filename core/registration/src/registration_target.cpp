#include "colrio/registration/registration_target.hpp"

#include <algorithm>
#include <stdexcept>

namespace colrio::registration {

void normalise_intensity(const std::vector<float>& raw, std::vector<float>& normalised,
                         std::vector<float>& scratch) {
  normalised.resize(raw.size());
  if (raw.empty()) return;
  scratch = raw;
  const std::size_t q = scratch.size() * 99 / 100;
  std::nth_element(scratch.begin(), scratch.begin() + static_cast<std::ptrdiff_t>(q), scratch.end());
  const float scale = scratch[q];
  for (std::size_t i = 0; i < raw.size(); ++i)
    normalised[i] = scale > 0.f ? std::clamp(raw[i] / scale, 0.f, 1.f) : 0.f;
}

void KdTreeTarget::reset(GicpCloud cloud) {
  if (cloud.covariances.size() != cloud.points.size())
    throw std::invalid_argument("KdTreeTarget: cloud has " + std::to_string(cloud.points.size()) +
                                " points but " + std::to_string(cloud.covariances.size()) + " covariances");
  if (cloud.has_intensity() && cloud.intensity.size() != cloud.points.size())
    throw std::invalid_argument("KdTreeTarget: intensity channel length differs from the points");
  cloud_ = std::move(cloud);
  tree_.build(cloud_.points);
}

}  // namespace colrio::registration
