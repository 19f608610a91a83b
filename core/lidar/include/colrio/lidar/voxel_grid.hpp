#pragma once
// Voxel-grid downsampling: one point per occupied cubic voxel, the centroid of its points, with the
// intensity averaged. Hash-based (no sort), deterministic: output points come in the order their
// voxels were first hit by the input. The per-point time and ring channels are not kept (a
// centroid has no single firing time or beam). Non-finite points and points beyond about one
// million voxels from the origin are skipped.
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "colrio/geometry/point_cloud.hpp"

namespace colrio::lidar {

class VoxelGrid {
 public:
  explicit VoxelGrid(double leaf_size);

  double leaf_size() const { return leaf_size_; }

  /// Downsamples `in` into `out` (overwritten). Reuses internal buffers across calls, so one
  /// VoxelGrid per thread and stream avoids per-scan allocation.
  void filter(const geometry::PointCloud& in, geometry::PointCloud& out);

  /// The same over a cloud given in parts (a map of many keyframes, never held whole): clear(),
  /// add() each part, result(). The output is filter()'s on the parts concatenated; intensity only
  /// when every part has it.
  void clear();
  void add(const geometry::PointCloud& in);
  void result(geometry::PointCloud& out) const;

 private:
  void rehash(int bits);

  struct Voxel {
    Eigen::Vector3d sum;
    double intensity_sum;
    std::uint32_t count;
  };
  double leaf_size_;
  double inverse_leaf_;
  std::vector<std::int32_t> table_;  // open addressing: voxel index or -1
  std::vector<std::uint64_t> keys_;  // key of each voxel, by voxel index
  std::vector<Voxel> voxels_;
  int bits_ = 0;                // table_ has 2^bits_ slots
  bool with_intensity_ = true;  // every part added since clear() had intensity
};

/// One-shot convenience wrapper around VoxelGrid.
geometry::PointCloud voxel_downsample(const geometry::PointCloud& in, double leaf_size);

}  // namespace colrio::lidar
