#include "colrio/registration/kdtree.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace colrio::registration {
namespace {

constexpr std::int32_t kLeafSize = 12;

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

void KdTree::build(const std::vector<Eigen::Vector3f>& points) {
  if (points.size() > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max() / 2))
    throw std::invalid_argument("KdTree: too many points (" + std::to_string(points.size()) + ")");
  const auto n = static_cast<std::int32_t>(points.size());
  index_.resize(points.size());
  for (std::int32_t i = 0; i < n; ++i) index_[static_cast<std::size_t>(i)] = i;
  nodes_.clear();
  nodes_.reserve(static_cast<std::size_t>(4 * n / kLeafSize + 2));
  if (n > 0) build_node(points, 0, n);
  points_.resize(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3f& p = points[static_cast<std::size_t>(index_[i])];
    points_[i] = Eigen::Vector4f(p.x(), p.y(), p.z(), 0.f);
  }
}

std::int32_t KdTree::build_node(const std::vector<Eigen::Vector3f>& src, std::int32_t first,
                                std::int32_t last) {
  const auto self = static_cast<std::int32_t>(nodes_.size());
  nodes_.push_back(Node{0.f, -1, first, last});
  if (last - first <= kLeafSize) return self;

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
  const float split = at(mid)[axis];
  build_node(src, first, mid);
  const std::int32_t right = build_node(src, mid, last);
  Node& node = nodes_[static_cast<std::size_t>(self)];
  node.axis = axis;
  node.split = split;
  node.first = right;
  node.last = 0;
  return self;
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
  const Eigen::Vector4f q4(q.x(), q.y(), q.z(), 0.f);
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
    for (std::int32_t i = node.first; i < node.last; ++i) {
      const float d = (points_[static_cast<std::size_t>(i)] - q4).squaredNorm();
      if (d < worst) {
        result.add(i, d);
        worst = result.worst();
      }
    }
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
  for (int i = 0; i < best.count; ++i) indices[i] = index_[static_cast<std::size_t>(indices[i])];
  return best.count;
}

bool KdTree::nearest(const Eigen::Vector3f& query, float max_sq_dist, int* index, float* sq_dist) const {
  if (nodes_.empty()) return false;
  OneBest best;
  best.d2 = max_sq_dist;
  search(query, best);
  if (best.idx < 0) return false;
  *index = index_[static_cast<std::size_t>(best.idx)];
  *sq_dist = best.d2;
  return true;
}

}  // namespace colrio::registration
