#pragma once
// A static 3-D kd-tree for exact k-nearest-neighbour queries on float points (our own: PCL's
// tree opens an OpenMP region per query, see DESIGN.md section 8). Splits are at the median of
// the widest axis; the search prunes with the incremental box distance (Arya and Mount). Points
// are copied into leaf order as blocks of four (x x x x y y y y z z z z), each leaf padded to
// whole blocks with points at infinity, so a leaf scan computes four distances at once and
// branches only on the few that beat the current k-th best.
#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Core>
#include <Eigen/StdVector>

#include "colrio/registration/thread_pool.hpp"

namespace colrio::registration {

class KdTree {
 public:
  static constexpr int kMaxK = 64;

  KdTree() = default;
  explicit KdTree(const std::vector<Eigen::Vector3f>& points) { build(points); }

  /// (Re)builds over `points`; the returned indices refer to this vector. Reuses storage.
  void build(const std::vector<Eigen::Vector3f>& points);
  /// The same tree, its lower levels built on the pool's threads.
  void build(const std::vector<Eigen::Vector3f>& points, ThreadPool& pool);

  std::size_t size() const { return index_.size(); }
  bool empty() const { return index_.empty(); }

  /// Up to k (1..kMaxK) nearest points with squared distance below max_sq_dist, nearest first.
  /// Writes their input indices and squared distances; returns how many were found.
  int knn(const Eigen::Vector3f& query, int k, int* indices, float* sq_dists,
          float max_sq_dist = std::numeric_limits<float>::infinity()) const;

  /// The same points as knn() in no particular order: cheaper where only the set matters.
  int knn_unordered(const Eigen::Vector3f& query, int k, int* indices, float* sq_dists,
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

  struct Subtree {
    std::int32_t first, last;  // range of index_
    std::int32_t node;         // its root's place in nodes_
  };
  static std::int32_t subtree_nodes(std::int32_t n);
  void build_tree(const std::vector<Eigen::Vector3f>& points, ThreadPool* pool);
  // Builds t; at split_depth 0 it is queued in `pending` instead (-1: build it all).
  void build_node(const std::vector<Eigen::Vector3f>& src, const Subtree& t, int split_depth,
                  std::vector<Subtree>* pending);
  template <typename Result>
  void search(const Eigen::Vector3f& q, Result& result) const;

  // Median splits halve the points per level, so depth <= log2(2^31) + 1.
  static constexpr int kMaxDepth = 40;

  std::vector<Node> nodes_;  // leaves: [first, last) are slots, whole blocks of four
  // Slot-ordered coordinates, 12 floats per block of four slots; padding slots lie at infinity.
  std::vector<float, Eigen::aligned_allocator<float>> blocks_;
  std::vector<std::int32_t> slot_index_;  // slot -> input index (-1 for padding)
  std::vector<std::int32_t> index_;       // leaf order -> input index
};

}  // namespace colrio::registration
