#pragma once
// A static 3-D kd-tree for exact k-nearest-neighbour queries on float points (our own: PCL's
// tree opens an OpenMP region per query, see DESIGN.md section 8). Points are copied into leaf
// order so a leaf scan reads contiguous memory; splits are at the median of the widest axis;
// the search prunes with the incremental box distance (Arya and Mount).
#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Core>
#include <Eigen/StdVector>

namespace colrio::registration {

class KdTree {
 public:
  static constexpr int kMaxK = 64;

  KdTree() = default;
  explicit KdTree(const std::vector<Eigen::Vector3f>& points) { build(points); }

  /// (Re)builds over `points`; the returned indices refer to this vector. Reuses storage.
  void build(const std::vector<Eigen::Vector3f>& points);

  std::size_t size() const { return points_.size(); }
  bool empty() const { return points_.empty(); }

  /// Up to k (1..kMaxK) nearest points with squared distance below max_sq_dist, nearest first.
  /// Writes their input indices and squared distances; returns how many were found.
  int knn(const Eigen::Vector3f& query, int k, int* indices, float* sq_dists,
          float max_sq_dist = std::numeric_limits<float>::infinity()) const;

  /// Input indices in the tree's leaf order: consecutive entries are spatial neighbours, so
  /// queries issued in this order can bound each search by the previous one's result.
  const std::vector<std::int32_t>& leaf_order() const { return index_; }

  /// The nearest point within max_sq_dist; false if there is none.
  bool nearest(const Eigen::Vector3f& query, float max_sq_dist, int* index, float* sq_dist) const;

 private:
  struct Node {
    float split;         // inner: split coordinate
    std::int32_t axis;   // inner: 0..2; leaf: -1
    std::int32_t first;  // inner: index of the right child (left is this + 1); leaf: first point
    std::int32_t last;   // leaf: one past the last point
  };

  std::int32_t build_node(const std::vector<Eigen::Vector3f>& src, std::int32_t first, std::int32_t last);
  template <typename Result>
  void search(const Eigen::Vector3f& q, Result& result) const;

  // Median splits halve the points per level, so depth <= log2(2^31) + 1.
  static constexpr int kMaxDepth = 40;

  std::vector<Node> nodes_;
  // In leaf order, w = 0: 16-byte points let Eigen compute distances with SIMD.
  std::vector<Eigen::Vector4f, Eigen::aligned_allocator<Eigen::Vector4f>> points_;
  std::vector<std::int32_t> index_;      // leaf order -> input index
};

}  // namespace colrio::registration
