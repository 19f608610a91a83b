#include "colrio/place/scan_context.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace colrio::place {
namespace {

constexpr int kMaxBins = std::numeric_limits<std::uint16_t>::max();
constexpr double kTwoPi = 6.283185307179586476925286766559;

void check_shape(int rings, int sectors, const char* who) {
  if (rings < 1 || rings > kMaxBins || sectors < 1 || sectors > kMaxBins)
    throw std::invalid_argument(std::string(who) + ": shape " + std::to_string(rings) + "x" +
                                std::to_string(sectors) + " (rings x sectors) must be 1.." +
                                std::to_string(kMaxBins) + " in both");
}

}  // namespace

void ScanContextParams::validate() const {
  check_shape(rings, sectors, "ScanContextParams");
  if (!(std::isfinite(max_radius) && max_radius > 0.0f))
    throw std::invalid_argument("ScanContextParams: max_radius " + std::to_string(max_radius) +
                                " must be a positive number of metres");
  if (!std::isfinite(height_offset))
    throw std::invalid_argument("ScanContextParams: height_offset is not finite");
}

ScanContext ScanContext::from_cloud(const geometry::PointCloud& cloud, const ScanContextParams& params,
                                    const Eigen::Vector2f& origin) {
  params.validate();
  if (!origin.allFinite()) throw std::invalid_argument("ScanContext::from_cloud: polar origin is not finite");
  ScanContext sc;
  sc.rings_ = params.rings;
  sc.sectors_ = params.sectors;
  sc.values_.assign(static_cast<std::size_t>(params.rings) * params.sectors, 0.0f);
  // Bin widths in double so that a point on a bin edge lands in the same bin on every platform.
  const double rings_per_metre = params.rings / static_cast<double>(params.max_radius);
  const double sectors_per_radian = params.sectors / kTwoPi;
  for (std::size_t i = 0; i < cloud.xyz.size(); ++i) {
    const Eigen::Vector3f& p = cloud.xyz[i];
    if (!p.allFinite())
      throw std::invalid_argument("ScanContext::from_cloud: point " + std::to_string(i) + " of " +
                                  std::to_string(cloud.size()) + " is not finite");
    const double x = double{p.x()} - origin.x(), y = double{p.y()} - origin.y();
    const double r = std::sqrt(x * x + y * y);
    if (r >= params.max_radius) continue;
    double azimuth = std::atan2(y, x);  // (-pi, pi], counter-clockwise from +x
    if (azimuth < 0.0) azimuth += kTwoPi;
    const int ring = std::min(static_cast<int>(r * rings_per_metre), params.rings - 1);
    const int sector = std::min(static_cast<int>(azimuth * sectors_per_radian), params.sectors - 1);
    float& bin = sc.values_[static_cast<std::size_t>(ring) * params.sectors + sector];
    bin = std::max(bin, p.z() + params.height_offset);
  }
  sc.compute_keys();
  return sc;
}

ScanContext ScanContext::from_row_major(int rings, int sectors, std::vector<float> values) {
  check_shape(rings, sectors, "ScanContext::from_row_major");
  const std::size_t n = static_cast<std::size_t>(rings) * sectors;
  if (values.size() != n)
    throw std::invalid_argument("ScanContext::from_row_major: " + std::to_string(values.size()) +
                                " values for a " + std::to_string(rings) + "x" + std::to_string(sectors) +
                                " descriptor, which needs " + std::to_string(n));
  for (std::size_t k = 0; k < n; ++k) {
    if (!(std::isfinite(values[k]) && values[k] >= 0.0f))
      throw std::invalid_argument("ScanContext::from_row_major: element (ring " + std::to_string(k / sectors) +
                                  ", sector " + std::to_string(k % sectors) + ") = " +
                                  std::to_string(values[k]) + " is not a finite non-negative number");
  }
  ScanContext sc;
  sc.rings_ = rings;
  sc.sectors_ = sectors;
  sc.values_ = std::move(values);
  sc.compute_keys();
  return sc;
}

void ScanContext::compute_keys() {
  ring_key_.assign(rings_, 0.0f);
  sector_key_.assign(sectors_, 0.0f);
  column_norms_.assign(sectors_, 0.0f);
  for (int r = 0; r < rings_; ++r) {
    const float* row = values_.data() + static_cast<std::size_t>(r) * sectors_;
    double sum = 0.0;
    for (int s = 0; s < sectors_; ++s) {
      sum += row[s];
      sector_key_[s] += row[s];
      column_norms_[s] += row[s] * row[s];
    }
    ring_key_[r] = static_cast<float>(sum / sectors_);
  }
  for (int s = 0; s < sectors_; ++s) {
    sector_key_[s] /= static_cast<float>(rings_);
    column_norms_[s] = std::sqrt(column_norms_[s]);
  }
}

std::vector<LateralAugmentation> augment_laterally(const geometry::PointCloud& cloud,
                                                   const ScanContextParams& params,
                                                   const std::vector<float>& lateral_offsets) {
  std::vector<LateralAugmentation> out;
  out.reserve(lateral_offsets.size());
  for (const float offset : lateral_offsets) {
    if (!std::isfinite(offset)) throw std::invalid_argument("augment_laterally: a lateral offset is not finite");
    if (offset == 0.0f) continue;  // that is the keyframe's own descriptor
    out.push_back({offset, ScanContext::from_cloud(cloud, params, Eigen::Vector2f(0.0f, offset))});
  }
  return out;
}

}  // namespace colrio::place
