#include "colrio/sim/world.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace colrio::sim {
namespace {

constexpr double kEps = 1e-6;  // rays start this far from their origin: no self-hits

// A ray prepared for box tests: 1 / d with zeros replaced by a tiny number, so the slab
// arithmetic needs no special cases.
struct BoxRay {
  BoxRay(const Eigen::Vector3d& origin, const Eigen::Vector3d& d) {
    for (int a = 0; a < 3; ++a) {
      o[a] = origin[a];
      inv_d[a] = 1.0 / (std::fabs(d[a]) > 1e-300 ? d[a] : std::copysign(1e-300, d[a]));
    }
  }
  /// Whether the ray meets the box [lo, hi] for t in [0, t_max], and over which [t_near, t_far].
  bool clip(const double lo[3], const double hi[3], double t_max, double& t_near, double& t_far) const {
    t_near = 0.0, t_far = t_max;
    for (int a = 0; a < 3; ++a) {
      const double ta = (lo[a] - o[a]) * inv_d[a], tb = (hi[a] - o[a]) * inv_d[a];
      t_near = std::max(t_near, std::min(ta, tb));
      t_far = std::min(t_far, std::max(ta, tb));
    }
    return t_near <= t_far;
  }

  double o[3], inv_d[3];
};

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
  double t_near, t_far;
  if (!BoxRay(o, d).clip(lo, hi, t_max, t_near, t_far)) return false;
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
  for (const auto& p : primitives_) {
    if (!p.pose.matrix().allFinite() || !p.size.allFinite() || (p.size.array() <= 0.0).any())
      throw std::invalid_argument("primitive '" + p.name + "': sizes must be positive and finite");
    if (!(p.mean_free_path >= 0.0) || !std::isfinite(p.mean_free_path) ||
        (p.mean_free_path > 0.0 && p.shape != Shape::Sphere))
      throw std::invalid_argument("primitive '" + p.name + "': only a sphere may be porous, with a finite mean free path");
    local_.push_back({p.pose.linear().transpose(), -(p.pose.linear().transpose() * p.pose.translation())});
  }
  build_grid();
}

void World::build_grid() {
  if (primitives_.empty()) return;
  std::vector<Eigen::AlignedBox3d> boxes;
  for (const auto& p : primitives_) grid_box_.extend(boxes.emplace_back(bounds(p)));
  // About four columns per primitive: a column holds few primitives, and a ray crosses few
  // empty ones. At most 1024 columns a side.
  const Eigen::Vector2d extent = grid_box_.sizes().head<2>();
  const double cell = std::max(std::sqrt(extent.prod() / (4.0 * primitives_.size())), extent.maxCoeff() / 1024.0);
  const int nx = static_cast<int>(extent.x() / cell) + 1, ny = static_cast<int>(extent.y() / cell) + 1;
  grid_ = {grid_box_.min().head<2>(), cell, 1.0 / cell, 0, nx - 1, 0, ny - 1};
  auto column = [&](double v, int a) {
    return std::clamp(static_cast<int>((v - grid_.origin[a]) * grid_.inv_size), 0, a == 0 ? nx - 1 : ny - 1);
  };
  // Two passes over the columns each primitive's bounds overlap: count, then fill.
  columns_.assign(static_cast<std::size_t>(nx) * ny, {std::numeric_limits<double>::infinity(),
                                                      -std::numeric_limits<double>::infinity()});
  column_start_.assign(columns_.size() + 1, 0);
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<std::uint32_t> cursor(column_start_.begin(), column_start_.end() - 1);
    for (std::uint32_t p = 0; p < boxes.size(); ++p) {
      const auto& box = boxes[p];
      for (int j = column(box.min().y(), 1); j <= column(box.max().y(), 1); ++j)
        for (int i = column(box.min().x(), 0); i <= column(box.max().x(), 0); ++i) {
          const std::size_t k = static_cast<std::size_t>(j) * nx + i;
          if (pass == 0) {
            ++column_start_[k + 1];
            columns_[k].z_lo = std::min(columns_[k].z_lo, box.min().z());
            columns_[k].z_hi = std::max(columns_[k].z_hi, box.max().z());
          } else {
            items_[cursor[k]++] = p;
          }
        }
    }
    if (pass == 0) {
      for (std::size_t k = 0; k < columns_.size(); ++k) column_start_[k + 1] += column_start_[k];
      items_.resize(column_start_.back());
    }
  }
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

namespace {
bool intersect_local(const Primitive& p, const Eigen::Matrix3d& R_lw, const Eigen::Vector3d& t_lw,
                     const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max, Hit& hit) {
  const Eigen::Vector3d ol = R_lw * o + t_lw;
  const Eigen::Vector3d dl = R_lw * d;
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
  return true;
}
}  // namespace

bool World::intersect(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                      Hit& hit) {
  const Eigen::Matrix3d R_lw = p.pose.linear().transpose();
  return intersect_local(p, R_lw, -(R_lw * p.pose.translation()), o, d, t_max, hit);
}

bool World::intersect_primitive(int index, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                                Hit& hit) const {
  const Local& L = local_[index];
  if (!intersect_local(primitives_[index], L.R_lw, L.t_lw, o, d, t_max, hit)) return false;
  hit.primitive = index;
  return true;
}

double World::exit_distance(int index, const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
  const Primitive& p = primitives_.at(static_cast<std::size_t>(index));
  if (p.shape != Shape::Sphere) throw std::invalid_argument("exit_distance: '" + p.name + "' is not a sphere");
  const Eigen::Vector3d oc = o - p.pose.translation();
  const double b = oc.dot(d), c = oc.squaredNorm() - p.size.x() * p.size.x();
  return -b + std::sqrt(std::max(b * b - c, 0.0));
}

bool World::intersect_ground(const GridRay& ray, Hit& hit) const {
  double t;
  Eigen::Vector3d n;
  if (!terrain_.intersect(ray, hit.t, t, n) || t <= kEps) return false;
  hit.t = t;
  hit.normal = n;
  hit.reflectance = terrain_.spec().reflectance;
  hit.primitive = Hit::kGround;
  return true;
}

std::optional<Hit> World::cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max, int hint) const {
  Hit best;  // best.t bounds every test below: the nearer the first hit, the less is searched
  best.t = t_max;
  bool found = false;
  const GridRay ray(o, d);
  const bool ground_first = hint == Hit::kGround;
  if (ground_first)
    found = intersect_ground(ray, best);
  else if (hint >= 0 && hint < static_cast<int>(primitives_.size()))
    found = intersect_primitive(hint, o, d, best.t, best);
  double t0 = 0.0, t1 = best.t;
  if (!items_.empty() && ray.clip_box(grid_box_.min(), grid_box_.max(), t0, t1)) {
    // The last primitives tested (a ring buffer): one that spans several columns is tested once.
    constexpr int kRecent = 16;
    int recent[kRecent], tested = 0;
    auto seen = [&](int prim) {
      const int* begin = recent;
      const int* end = recent + std::min(tested, kRecent);
      return prim == hint || std::find(begin, end, prim) != end;
    };
    walk_cells(grid_, ray, t0, t1, [&](int i, int j, double ta, double tb) {
      if (ta > best.t) return true;
      const std::size_t k = static_cast<std::size_t>(j) * (grid_.i1 + 1) + i;
      const Column& column = columns_[k];
      if (ray.misses(column.z_lo, column.z_hi, ta, tb)) return false;
      for (std::uint32_t n = column_start_[k]; n < column_start_[k + 1]; ++n) {
        const int prim = static_cast<int>(items_[n]);
        if (seen(prim)) continue;
        recent[tested++ % kRecent] = prim;
        if (intersect_primitive(prim, o, d, best.t, best)) found = true;
      }
      // Whatever a later column holds and this one does not lies beyond tb: a hit here is final.
      return best.t <= tb;
    });
  }
  if (!ground_first && intersect_ground(ray, best)) found = true;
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
