#include "colrio/lidar/voxel_grid.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace colrio::lidar {
namespace {

constexpr std::int64_t kCoordBits = 21;
constexpr std::int64_t kCoordOffset = std::int64_t{1} << (kCoordBits - 1);  // +-1M voxels

// Fibonacci hashing of the packed voxel coordinates to `bits` bits.
inline std::size_t slot_of(std::uint64_t key, int bits) {
  return static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ull) >> (64 - bits));
}

}  // namespace

VoxelGrid::VoxelGrid(double leaf_size) : leaf_size_(leaf_size), inverse_leaf_(1.0 / leaf_size) {
  if (!(leaf_size > 0.0) || !std::isfinite(leaf_size))
    throw std::invalid_argument("VoxelGrid: leaf size must be positive and finite, got " +
                                std::to_string(leaf_size));
}

void VoxelGrid::clear() {
  table_.clear();
  keys_.clear();
  voxels_.clear();
  bits_ = 0;
  with_intensity_ = true;
}

void VoxelGrid::rehash(int bits) {
  bits_ = bits;
  table_.assign(std::size_t{1} << bits, -1);
  const std::size_t mask = (std::size_t{1} << bits) - 1;
  for (std::size_t k = 0; k < keys_.size(); ++k) {
    std::size_t s = slot_of(keys_[k], bits);
    while (table_[s] >= 0) s = (s + 1) & mask;
    table_[s] = static_cast<std::int32_t>(k);
  }
}

void VoxelGrid::add(const geometry::PointCloud& in) {
  if (!in.consistent()) throw std::invalid_argument("VoxelGrid: channels have different lengths");
  with_intensity_ = with_intensity_ && in.has_intensity();
  if (bits_ == 0) rehash(4);
  for (std::size_t i = 0; i < in.size(); ++i) {
    const Eigen::Vector3d p = in.xyz[i].cast<double>();
    if (!p.allFinite()) continue;
    std::uint64_t key = 0;
    bool in_range = true;
    for (int a = 0; a < 3; ++a) {
      const double x = p[a] * inverse_leaf_;
      if (!(std::abs(x) < static_cast<double>(kCoordOffset - 1))) {
        in_range = false;
        break;
      }
      // floor without the libm call (no SSE4.1 round instruction in a portable build)
      auto c = static_cast<std::int64_t>(x);
      c -= static_cast<double>(c) > x;
      key = (key << kCoordBits) | static_cast<std::uint64_t>(c + kCoordOffset);
    }
    if (!in_range) continue;
    if (2 * (voxels_.size() + 1) > table_.size()) rehash(bits_ + 1);  // load factor at most 1/2
    const std::size_t mask = table_.size() - 1;
    std::size_t s = slot_of(key, bits_);
    while (table_[s] >= 0 && keys_[static_cast<std::size_t>(table_[s])] != key) s = (s + 1) & mask;
    if (table_[s] < 0) {
      table_[s] = static_cast<std::int32_t>(voxels_.size());
      keys_.push_back(key);
      voxels_.push_back(Voxel{Eigen::Vector3d::Zero(), 0.0, 0});
    }
    Voxel& v = voxels_[static_cast<std::size_t>(table_[s])];
    v.sum += p;
    if (with_intensity_) v.intensity_sum += in.intensity[i];
    ++v.count;
  }
}

void VoxelGrid::result(geometry::PointCloud& out) const {
  out.clear();
  out.xyz.resize(voxels_.size());
  if (with_intensity_) out.intensity.resize(voxels_.size());
  for (std::size_t k = 0; k < voxels_.size(); ++k) {
    const double inv = 1.0 / voxels_[k].count;
    out.xyz[k] = (voxels_[k].sum * inv).cast<float>();
    if (with_intensity_) out.intensity[k] = static_cast<float>(voxels_[k].intensity_sum * inv);
  }
}

void VoxelGrid::filter(const geometry::PointCloud& in, geometry::PointCloud& out) {
  clear();
  int bits = 4;
  while ((std::size_t{1} << bits) < 2 * in.size()) ++bits;  // sized once for the whole scan
  rehash(bits);
  add(in);
  result(out);
}

geometry::PointCloud voxel_downsample(const geometry::PointCloud& in, double leaf_size) {
  VoxelGrid grid(leaf_size);
  geometry::PointCloud out;
  grid.filter(in, out);
  return out;
}

}  // namespace colrio::lidar
