#include "colrio/sim/world.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace colrio::sim {
namespace {

constexpr double kEps = 1e-6;  // rays start this far from their origin: no self-hits
constexpr int kLeafSize = 2;

bool slab(const double lo[3], const double hi[3], const Eigen::Vector3d& o, const Eigen::Vector3d& inv_d,
          double t_max, double& t_near) {
  double t0 = 0.0, t1 = t_max;
  for (int a = 0; a < 3; ++a) {
    double ta = (lo[a] - o[a]) * inv_d[a];
    double tb = (hi[a] - o[a]) * inv_d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = ta > t0 ? ta : t0;
    t1 = tb < t1 ? tb : t1;
  }
  t_near = t0;
  return t0 <= t1;
}

bool intersect_box(const Eigen::Vector3d& h, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                   double& t, Eigen::Vector3d& n) {
  double t_in = -std::numeric_limits<double>::infinity(), t_out = std::numeric_limits<double>::infinity();
  int axis_in = 0, axis_out = 0;
  for (int a = 0; a < 3; ++a) {
    if (std::fabs(d[a]) < 1e-15) {
      if (o[a] < -h[a] || o[a] > h[a]) return false;
      continue;
    }
    double ta = (-h[a] - o[a]) / d[a], tb = (h[a] - o[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    if (ta > t_in) t_in = ta, axis_in = a;
    if (tb < t_out) t_out = tb, axis_out = a;
  }
  if (t_in > t_out) return false;
  int axis;
  if (t_in > kEps) {
    t = t_in, axis = axis_in;
  } else if (t_out > kEps) {  // origin inside the solid: the ray is stopped at once
    t = kEps, axis = axis_out;
  } else {
    return false;
  }
  if (t > t_max) return false;
  n = Eigen::Vector3d::Zero();
  n[axis] = d[axis] > 0.0 ? -1.0 : 1.0;
  return true;
}

bool intersect_cylinder(double r, double hh, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                        double& t, Eigen::Vector3d& n) {
  double best = t_max;
  bool found = false;
  const double a = d.x() * d.x() + d.y() * d.y();
  const double c = o.x() * o.x() + o.y() * o.y() - r * r;
  if (c <= 0.0 && std::fabs(o.z()) <= hh) {  // inside the solid
    t = kEps;
    n = -d;
    return kEps <= t_max;
  }
  if (a > 1e-15) {
    const double b = o.x() * d.x() + o.y() * d.y();
    const double disc = b * b - a * c;
    if (disc >= 0.0) {
      const double sq = std::sqrt(disc);
      for (double tc : {(-b - sq) / a, (-b + sq) / a}) {
        if (tc > kEps && tc < best && std::fabs(o.z() + tc * d.z()) <= hh) {
          best = tc;
          n = Eigen::Vector3d(o.x() + tc * d.x(), o.y() + tc * d.y(), 0.0) / r;
          found = true;
          break;
        }
      }
    }
  }
  if (std::fabs(d.z()) > 1e-15) {
    for (double s : {-1.0, 1.0}) {
      const double tc = (s * hh - o.z()) / d.z();
      if (tc > kEps && tc < best) {
        const double x = o.x() + tc * d.x(), y = o.y() + tc * d.y();
        if (x * x + y * y <= r * r) {
          best = tc;
          n = Eigen::Vector3d(0.0, 0.0, s);
          found = true;
        }
      }
    }
  }
  if (found) t = best;
  return found;
}

bool intersect_sphere(double r, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max, double& t,
                      Eigen::Vector3d& n) {
  const double b = o.dot(d);
  const double c = o.squaredNorm() - r * r;
  if (c <= 0.0) {
    t = kEps;
    n = -d;
    return kEps <= t_max;
  }
  const double disc = b * b - c;
  if (disc < 0.0) return false;
  const double tc = -b - std::sqrt(disc);
  if (tc <= kEps || tc > t_max) return false;
  t = tc;
  n = (o + tc * d) / r;
  return true;
}

double torus_distance(double R, double r, const Eigen::Vector3d& p) {
  const double q = std::hypot(p.x(), p.y()) - R;
  return std::hypot(q, p.z()) - r;
}

// Sphere tracing with the exact distance function, inside the torus' bounding box.
bool intersect_torus(double R, double r, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                     double& t, Eigen::Vector3d& n) {
  const double lo[3] = {-(R + r), -(R + r), -r}, hi[3] = {R + r, R + r, r};
  const Eigen::Vector3d inv_d = d.cwiseInverse();
  double t_near;
  if (!slab(lo, hi, o, inv_d, t_max, t_near)) return false;
  double t_far = t_max;
  for (int a = 0; a < 3; ++a) {
    const double ta = (lo[a] - o[a]) * inv_d[a], tb = (hi[a] - o[a]) * inv_d[a];
    t_far = std::min(t_far, std::max(ta, tb));
  }
  double tc = std::max(t_near, kEps);
  for (int i = 0; i < 256 && tc <= t_far; ++i) {
    const Eigen::Vector3d p = o + tc * d;
    const double dist = torus_distance(R, r, p);
    if (dist < 1e-5) {
      if (dist < -1e-3 && i == 0 && tc <= kEps) {  // origin inside the tube
        t = kEps;
        n = -d;
        return true;
      }
      const double rho = std::max(std::hypot(p.x(), p.y()), 1e-12);
      const Eigen::Vector3d centre(p.x() * R / rho, p.y() * R / rho, 0.0);
      n = (p - centre).normalized();
      t = tc;
      return true;
    }
    tc += dist;
  }
  return false;
}

}  // namespace

World::World(Terrain terrain, std::vector<Primitive> primitives)
    : terrain_(std::move(terrain)), primitives_(std::move(primitives)) {
  std::vector<Eigen::AlignedBox3d> boxes;
  std::vector<Eigen::Vector3d> centers;
  for (const auto& p : primitives_) {
    if (!p.pose.matrix().allFinite() || !p.size.allFinite() || (p.size.array() <= 0.0).any())
      throw std::invalid_argument("primitive '" + p.name + "': sizes must be positive and finite");
    local_.push_back({p.pose.linear().transpose(), -(p.pose.linear().transpose() * p.pose.translation())});
    boxes.push_back(bounds(p));
    centers.push_back(boxes.back().center());
  }
  order_.resize(primitives_.size());
  std::iota(order_.begin(), order_.end(), 0u);
  if (!primitives_.empty()) build(0, static_cast<std::uint32_t>(order_.size()), boxes, centers);
}

Eigen::AlignedBox3d World::bounds(const Primitive& p) {
  Eigen::Vector3d h = p.size;
  switch (p.shape) {
    case Shape::Box: h = p.size; break;
    case Shape::Cylinder: h = Eigen::Vector3d(p.size.x(), p.size.x(), p.size.y()); break;
    case Shape::Sphere: h = Eigen::Vector3d::Constant(p.size.x()); break;
    case Shape::Torus: h = Eigen::Vector3d(p.size.x() + p.size.y(), p.size.x() + p.size.y(), p.size.y()); break;
  }
  const Eigen::Vector3d e = p.pose.linear().cwiseAbs() * h;
  return Eigen::AlignedBox3d(p.pose.translation() - e, p.pose.translation() + e);
}

std::uint32_t World::build(std::uint32_t begin, std::uint32_t end, const std::vector<Eigen::AlignedBox3d>& boxes,
                           const std::vector<Eigen::Vector3d>& centers) {
  const auto index = static_cast<std::uint32_t>(nodes_.size());
  nodes_.push_back({});
  Eigen::AlignedBox3d box, centroid_box;
  for (std::uint32_t i = begin; i < end; ++i) {
    box.extend(boxes[order_[i]]);
    centroid_box.extend(centers[order_[i]]);
  }
  Node node;
  for (int a = 0; a < 3; ++a) {
    node.lo[a] = box.min()[a];
    node.hi[a] = box.max()[a];
  }
  if (end - begin <= kLeafSize) {
    node.first = begin;
    node.count = end - begin;
    nodes_[index] = node;
    return index;
  }
  int axis;
  centroid_box.sizes().maxCoeff(&axis);
  const std::uint32_t mid = begin + (end - begin) / 2;
  std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
                   [&](std::uint32_t a, std::uint32_t b) { return centers[a][axis] < centers[b][axis]; });
  build(begin, mid, boxes, centers);  // left child is index + 1
  node.first = build(mid, end, boxes, centers);
  node.count = 0;
  nodes_[index] = node;
  return index;
}

bool World::intersect_primitive(int index, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                                Hit& hit) const {
  const Primitive& p = primitives_[index];
  const Local& L = local_[index];
  const Eigen::Vector3d ol = L.R_lw * o + L.t_lw;
  const Eigen::Vector3d dl = L.R_lw * d;
  double t;
  Eigen::Vector3d n;
  bool found = false;
  switch (p.shape) {
    case Shape::Box: found = intersect_box(p.size, ol, dl, t_max, t, n); break;
    case Shape::Cylinder: found = intersect_cylinder(p.size.x(), p.size.y(), ol, dl, t_max, t, n); break;
    case Shape::Sphere: found = intersect_sphere(p.size.x(), ol, dl, t_max, t, n); break;
    case Shape::Torus: found = intersect_torus(p.size.x(), p.size.y(), ol, dl, t_max, t, n); break;
  }
  if (!found || t > t_max) return false;
  hit.t = t;
  hit.normal = p.pose.linear() * n;
  hit.reflectance = p.reflectance;
  hit.primitive = index;
  return true;
}

std::optional<Hit> World::cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max, int hint) const {
  Hit best;
  best.t = t_max;
  bool found = false;
  if (hint >= 0 && hint < static_cast<int>(primitives_.size()))
    found = intersect_primitive(hint, o, d, best.t, best);
  if (!nodes_.empty()) {
    Eigen::Vector3d inv_d;
    for (int a = 0; a < 3; ++a) inv_d[a] = 1.0 / (std::fabs(d[a]) > 1e-300 ? d[a] : std::copysign(1e-300, d[a]));
    std::uint32_t stack[64];
    int top = 0;
    double t_root;
    if (slab(nodes_[0].lo, nodes_[0].hi, o, inv_d, best.t, t_root)) stack[top++] = 0;
    while (top > 0) {
      const Node& node = nodes_[stack[--top]];
      if (node.count > 0) {
        for (std::uint32_t k = 0; k < node.count; ++k) {
          const int prim = static_cast<int>(order_[node.first + k]);
          if (prim != hint && intersect_primitive(prim, o, d, best.t, best)) found = true;
        }
        continue;
      }
      const std::uint32_t left = static_cast<std::uint32_t>(&node - nodes_.data()) + 1, right = node.first;
      double tl, tr;
      const bool hl = slab(nodes_[left].lo, nodes_[left].hi, o, inv_d, best.t, tl);
      const bool hr = slab(nodes_[right].lo, nodes_[right].hi, o, inv_d, best.t, tr);
      if (hl && hr) {  // nearer child on top of the stack
        stack[top++] = tl < tr ? right : left;
        stack[top++] = tl < tr ? left : right;
      } else if (hl) {
        stack[top++] = left;
      } else if (hr) {
        stack[top++] = right;
      }
    }
  }
  double t_ground;
  Eigen::Vector3d n_ground;
  if (terrain_.intersect(o, d, best.t, t_ground, n_ground) && t_ground > kEps) {
    best.t = t_ground;
    best.normal = n_ground;
    best.reflectance = terrain_.spec().reflectance;
    best.primitive = -1;
    found = true;
  }
  if (!found) return std::nullopt;
  return best;
}

std::optional<int> World::first_blocker(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const {
  const Eigen::Vector3d ab = b - a;
  const double length = ab.norm();
  if (length < 2.0 * kEps) return std::nullopt;
  const auto hit = cast(a, ab / length, length - kEps);
  if (!hit) return std::nullopt;
  return hit->primitive;
}

bool World::blocked(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const { return first_blocker(a, b).has_value(); }

}  // namespace colrio::sim
