#include "colrio/registration/kdtree.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace colrio::registration {
namespace {

// Leaves of 16 to 32 points: with four distances per instruction a longer leaf scan is cheaper
// than the descent it saves (measured against 8..64 on the real scans: best at 32 for the
// correspondence search, no worse for the covariances).
constexpr std::int32_t kLeafSize = 32;
constexpr std::int32_t kBlock = 4;  // slots per block of coordinates

constexpr std::int32_t round_up_to_block(std::int32_t slot) { return (slot + kBlock - 1) / kBlock * kBlock; }
// A leaf holds at most kLeafSize points, so at most this many slots: one bit each in a leaf scan.
constexpr std::int32_t kMaxLeafSlots = round_up_to_block(kLeafSize);
static_assert(kMaxLeafSlots <= 32, "leaf scan keeps one bit per slot in 32 bits");

// Sorted k-best buffer (insertion; measured cheaper than a heap or a sort-once buffer for k <= 20).
struct KBest {
  int k;
  int count = 0;
  int* idx;
  float* d2;
  float bound;
  float worst() const { return count < k ? bound : d2[count - 1]; }
  void add(int i, float d) {
    int pos = count < k ? count++ : k - 1;
    while (pos > 0 && d2[pos - 1] > d) {
      d2[pos] = d2[pos - 1];
      idx[pos] = idx[pos - 1];
      --pos;
    }
    d2[pos] = d;
    idx[pos] = i;
  }
};

// Unordered k-best set: appends until full, then replaces the farthest. When only the set
// matters (covariances), this avoids the sorted insertion's shifting and its mispredicted exits.
struct KSet {
  int k;
  int count = 0;
  int* idx;
  float* d2;
  float bound;
  int farthest = 0;
  float worst() const { return count < k ? bound : d2[farthest]; }
  void add(int i, float d) {
    const int pos = count < k ? count++ : farthest;
    d2[pos] = d;
    idx[pos] = i;
    if (count < k) return;
    farthest = 0;
    for (int j = 1; j < k; ++j)
      if (d2[j] > d2[farthest]) farthest = j;
  }
};

struct OneBest {
  int idx = -1;
  float d2;
  float worst() const { return d2; }
  void add(int i, float d) {
    idx = i;
    d2 = d;
  }
};

}  // namespace

// Nodes of the subtree over n points: the shape depends on n alone (median splits), so each
// subtree's place in nodes_ is known before it is built and subtrees can be built in parallel.
std::int32_t KdTree::subtree_nodes(std::int32_t n) {
  if (n <= kLeafSize) return 1;
  return 1 + subtree_nodes(n / 2) + subtree_nodes(n - n / 2);
}

void KdTree::build(const std::vector<Eigen::Vector3f>& points) { build_tree(points, nullptr); }

void KdTree::build(const std::vector<Eigen::Vector3f>& points, ThreadPool& pool) { build_tree(points, &pool); }

void KdTree::build_tree(const std::vector<Eigen::Vector3f>& points, ThreadPool* pool) {
  if (points.size() > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max() / 2))
    throw std::invalid_argument("KdTree: too many points (" + std::to_string(points.size()) + ")");
  const auto n = static_cast<std::int32_t>(points.size());
  index_.resize(points.size());
  for (std::int32_t i = 0; i < n; ++i) index_[static_cast<std::size_t>(i)] = i;
  nodes_.assign(n > 0 ? static_cast<std::size_t>(subtree_nodes(n)) : 0, Node{});
  if (n > 0) {
    // The top levels split serially; below them, one subtree per thread (medians: equal sizes).
    std::vector<Subtree> pending;
    const int threads = pool ? pool->num_threads() : 1;
    int depth = 0;
    while ((1 << depth) < threads) ++depth;
    build_node(points, Subtree{0, n, 0}, depth, &pending);
    if (pool && pending.size() > 1) {
      pool->run(static_cast<int>(pending.size()), [&](int t) {
        build_node(points, pending[static_cast<std::size_t>(t)], -1, nullptr);
      });
    } else {
      for (const Subtree& t : pending) build_node(points, t, -1, nullptr);
    }
  }
  // Leaves come in index_ order along nodes_ (left subtrees first); give each whole blocks of slots.
  std::int32_t slots = 0;
  for (const Node& node : nodes_)
    if (node.axis < 0) slots += round_up_to_block(node.last - node.first);
  blocks_.assign(3 * static_cast<std::size_t>(slots), std::numeric_limits<float>::infinity());
  slot_index_.assign(static_cast<std::size_t>(slots), -1);
  std::int32_t slot = 0;
  for (Node& node : nodes_) {
    if (node.axis >= 0) continue;
    const std::int32_t begin = slot;
    for (std::int32_t i = node.first; i < node.last; ++i, ++slot) {
      const std::int32_t input = index_[static_cast<std::size_t>(i)];
      const Eigen::Vector3f& p = points[static_cast<std::size_t>(input)];
      float* block = &blocks_[static_cast<std::size_t>(3 * (slot / kBlock * kBlock))];
      const std::int32_t lane = slot % kBlock;
      block[lane] = p.x();
      block[kBlock + lane] = p.y();
      block[2 * kBlock + lane] = p.z();
      slot_index_[static_cast<std::size_t>(slot)] = input;
    }
    slot = round_up_to_block(slot);
    node.first = begin;
    node.last = slot;
  }
}

void KdTree::build_node(const std::vector<Eigen::Vector3f>& src, const Subtree& t, int split_depth,
                        std::vector<Subtree>* pending) {
  if (split_depth == 0) {
    pending->push_back(t);
    return;
  }
  const std::int32_t first = t.first, last = t.last;
  Node& node = nodes_[static_cast<std::size_t>(t.node)];
  if (last - first <= kLeafSize) {
    node = Node{0.f, -1, first, last};
    return;
  }
  const auto at = [&](std::int32_t i) -> const Eigen::Vector3f& {
    return src[static_cast<std::size_t>(index_[static_cast<std::size_t>(i)])];
  };
  Eigen::Vector3f lo = at(first), hi = lo;
  for (std::int32_t i = first + 1; i < last; ++i) {
    lo = lo.cwiseMin(at(i));
    hi = hi.cwiseMax(at(i));
  }
  int axis = 0;
  (hi - lo).maxCoeff(&axis);
  const std::int32_t mid = first + (last - first) / 2;
  std::nth_element(index_.begin() + first, index_.begin() + mid, index_.begin() + last,
                   [&](std::int32_t a, std::int32_t b) {
                     return src[static_cast<std::size_t>(a)][axis] < src[static_cast<std::size_t>(b)][axis];
                   });
  const std::int32_t right = t.node + 1 + subtree_nodes(mid - first);
  node = Node{at(mid)[axis], axis, right, 0};
  build_node(src, Subtree{first, mid, t.node + 1}, split_depth - 1, pending);
  build_node(src, Subtree{mid, last, right}, split_depth - 1, pending);
}

template <typename Result>
void KdTree::search(const Eigen::Vector3f& q, Result& result) const {
  // Depth-first, near child first, without recursion. Each deferred far child carries the lower
  // bound of its squared distance (the incremental box distance: per-axis offsets to the cell).
  struct Deferred {
    std::int32_t node;
    float box_sq;
    float offsets[3];
  };
  Deferred stack[kMaxDepth];
  int top = 0;
  std::int32_t node_id = 0;
  float box_sq = 0.f;
  float offsets[3] = {0.f, 0.f, 0.f};
  for (;;) {
    const Node& node = nodes_[static_cast<std::size_t>(node_id)];
    if (node.axis >= 0) {
      const float diff = q[node.axis] - node.split;
      const float far_sq = box_sq - offsets[node.axis] + diff * diff;
      const std::int32_t near_child = diff < 0.f ? node_id + 1 : node.first;
      if (far_sq < result.worst()) {
        Deferred& d = stack[top++];
        d.node = diff < 0.f ? node.first : node_id + 1;
        d.box_sq = far_sq;
        d.offsets[0] = offsets[0];
        d.offsets[1] = offsets[1];
        d.offsets[2] = offsets[2];
        d.offsets[node.axis] = diff * diff;
      }
      node_id = near_child;
      continue;
    }
    float worst = result.worst();
#if defined(__SSE2__)
    // All distances of the leaf first, with one bit per slot below the current k-th best, then
    // only the few flagged slots: no branch per block.
    const __m128 qx = _mm_set1_ps(q.x()), qy = _mm_set1_ps(q.y()), qz = _mm_set1_ps(q.z());
    const __m128 limit = _mm_set1_ps(worst);
    alignas(16) float dist[kMaxLeafSlots];
    std::uint32_t below = 0;
    for (std::int32_t s = node.first, lane = 0; s < node.last; s += kBlock, lane += kBlock) {
      const float* block = &blocks_[static_cast<std::size_t>(3 * s)];
      const __m128 dx = _mm_sub_ps(_mm_load_ps(block), qx);
      const __m128 dy = _mm_sub_ps(_mm_load_ps(block + kBlock), qy);
      const __m128 dz = _mm_sub_ps(_mm_load_ps(block + 2 * kBlock), qz);
      const __m128 d = _mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy)), _mm_mul_ps(dz, dz));
      _mm_store_ps(dist + lane, d);
      below |= static_cast<std::uint32_t>(_mm_movemask_ps(_mm_cmplt_ps(d, limit))) << lane;
    }
    for (; below != 0; below &= below - 1) {
      const int lane = __builtin_ctz(below);
      if (dist[lane] < worst) {  // worst may have shrunk since the comparison
        result.add(node.first + lane, dist[lane]);
        worst = result.worst();
      }
    }
#else
    for (std::int32_t s = node.first; s < node.last; ++s) {
      const float* block = &blocks_[static_cast<std::size_t>(3 * (s / kBlock * kBlock))];
      const std::int32_t lane = s % kBlock;
      const float dx = block[lane] - q.x(), dy = block[kBlock + lane] - q.y(), dz = block[2 * kBlock + lane] - q.z();
      const float d = dx * dx + dy * dy + dz * dz;
      if (d < worst) {
        result.add(s, d);
        worst = result.worst();
      }
    }
#endif
    for (;;) {
      if (top == 0) return;
      const Deferred& d = stack[--top];
      if (d.box_sq < worst) {
        node_id = d.node;
        box_sq = d.box_sq;
        offsets[0] = d.offsets[0];
        offsets[1] = d.offsets[1];
        offsets[2] = d.offsets[2];
        break;
      }
    }
  }
}

int KdTree::knn(const Eigen::Vector3f& query, int k, int* indices, float* sq_dists,
                float max_sq_dist) const {
  if (k < 1 || k > kMaxK) throw std::invalid_argument("KdTree::knn: k must be in 1.." + std::to_string(kMaxK));
  if (nodes_.empty()) return 0;
  KBest best{k, 0, indices, sq_dists, max_sq_dist};
  search(query, best);
  for (int i = 0; i < best.count; ++i) indices[i] = slot_index_[static_cast<std::size_t>(indices[i])];
  return best.count;
}

int KdTree::knn_unordered(const Eigen::Vector3f& query, int k, int* indices, float* sq_dists,
                          float max_sq_dist) const {
  if (k < 1 || k > kMaxK)
    throw std::invalid_argument("KdTree::knn_unordered: k must be in 1.." + std::to_string(kMaxK));
  if (nodes_.empty()) return 0;
  KSet set{k, 0, indices, sq_dists, max_sq_dist};
  search(query, set);
  for (int i = 0; i < set.count; ++i) indices[i] = slot_index_[static_cast<std::size_t>(indices[i])];
  return set.count;
}

bool KdTree::nearest(const Eigen::Vector3f& query, float max_sq_dist, int* index, float* sq_dist) const {
  if (nodes_.empty()) return false;
  OneBest best;
  best.d2 = max_sq_dist;
  search(query, best);
  if (best.idx < 0) return false;
  *index = slot_index_[static_cast<std::size_t>(best.idx)];
  *sq_dist = best.d2;
  return true;
}

}  // namespace colrio::registration
