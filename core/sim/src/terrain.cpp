#include "colrio/sim/terrain.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace colrio::sim {

Terrain::Terrain(const TerrainSpec& spec) : spec_(spec) {
  if (!(spec.max.x() > spec.min.x() && spec.max.y() > spec.min.y()))
    throw std::invalid_argument("terrain: empty extent");
  if (!(spec.cell > 0.0)) throw std::invalid_argument("terrain: cell must be positive");
  nx_ = static_cast<int>(std::ceil((spec.max.x() - spec.min.x()) / spec.cell)) + 1;
  ny_ = static_cast<int>(std::ceil((spec.max.y() - spec.min.y()) / spec.cell)) + 1;
  if (static_cast<double>(nx_) * ny_ > 64e6) throw std::invalid_argument("terrain: grid too large (raise cell)");
  heights_.resize(static_cast<std::size_t>(nx_) * ny_);
  min_h_ = std::numeric_limits<double>::infinity();
  max_h_ = -min_h_;
  for (int j = 0; j < ny_; ++j)
    for (int i = 0; i < nx_; ++i) {
      const double h = height(spec.min.x() + i * spec.cell, spec.min.y() + j * spec.cell);
      heights_[static_cast<std::size_t>(j) * nx_ + i] = static_cast<float>(h);
      min_h_ = std::min(min_h_, h);
      max_h_ = std::max(max_h_, h);
    }
  tiles_x_ = (nx_ - 2) / kTile + 1;
  tiles_y_ = (ny_ - 2) / kTile + 1;
  tile_max_.assign(static_cast<std::size_t>(tiles_x_) * tiles_y_, -std::numeric_limits<float>::infinity());
  tile_slope_.assign(tile_max_.size(), 0.0f);
  for (int j = 0; j + 1 < ny_; ++j)
    for (int i = 0; i + 1 < nx_; ++i) {
      const std::size_t k = static_cast<std::size_t>(j) * nx_ + i;
      const float h00 = heights_[k], h10 = heights_[k + 1], h01 = heights_[k + nx_], h11 = heights_[k + nx_ + 1];
      // A bilinear patch's gradient is bounded by its largest edge differences.
      const double gx = std::max(std::fabs(h10 - h00), std::fabs(h11 - h01)) / spec.cell;
      const double gy = std::max(std::fabs(h01 - h00), std::fabs(h11 - h10)) / spec.cell;
      const std::size_t tile = static_cast<std::size_t>(j / kTile) * tiles_x_ + i / kTile;
      tile_max_[tile] = std::max({tile_max_[tile], h00, h10, h01, h11});
      tile_slope_[tile] = std::max(tile_slope_[tile], static_cast<float>(std::hypot(gx, gy) * 1.01 + 1e-9));
    }
  for (auto& m : tile_max_) m += 1e-3f;
  min_h_ -= 1e-3;
  max_h_ += 1e-3;
}

bool Terrain::contains(double x, double y) const {
  return x >= spec_.min.x() && x <= spec_.max.x() && y >= spec_.min.y() && y <= spec_.max.y();
}

TerrainDerivatives Terrain::derivatives(double x, double y) const {
  TerrainDerivatives d;
  d.h = spec_.base_height + spec_.slope.dot(Eigen::Vector2d(x, y));
  d.gradient = spec_.slope;
  for (const auto& b : spec_.bumps) {
    const Eigen::Vector2d r = Eigen::Vector2d(x, y) - b.center;
    const double s2 = b.radius * b.radius;
    const double g = b.height * std::exp(-0.5 * r.squaredNorm() / s2);
    d.h += g;
    d.gradient += -g / s2 * r;
    d.hessian += g / s2 * (r * r.transpose() / s2 - Eigen::Matrix2d::Identity());
  }
  for (const auto& w : spec_.waves) {
    const double k = 2.0 * M_PI / w.wavelength;
    const Eigen::Vector2d kv = k * Eigen::Vector2d(std::cos(w.direction), std::sin(w.direction));
    const double arg = kv.dot(Eigen::Vector2d(x, y)) + w.phase;
    d.h += w.amplitude * std::sin(arg);
    d.gradient += w.amplitude * std::cos(arg) * kv;
    d.hessian += -w.amplitude * std::sin(arg) * kv * kv.transpose();
  }
  return d;
}

double Terrain::grid_height(double x, double y) const { return grid_height(x, y, nullptr); }

double Terrain::grid_height(double x, double y, Eigen::Vector2d* gradient) const {
  const double u = std::clamp((x - spec_.min.x()) / spec_.cell, 0.0, nx_ - 1.000001);
  const double v = std::clamp((y - spec_.min.y()) / spec_.cell, 0.0, ny_ - 1.000001);
  const int i = static_cast<int>(u), j = static_cast<int>(v);
  const double fx = u - i, fy = v - j;
  const float* h = &heights_[static_cast<std::size_t>(j) * nx_ + i];
  const double h00 = h[0], h10 = h[1], h01 = h[nx_], h11 = h[nx_ + 1];
  if (gradient) {
    gradient->x() = ((1.0 - fy) * (h10 - h00) + fy * (h11 - h01)) / spec_.cell;
    gradient->y() = ((1.0 - fx) * (h01 - h00) + fx * (h11 - h10)) / spec_.cell;
  }
  return (1.0 - fy) * ((1.0 - fx) * h00 + fx * h10) + fy * ((1.0 - fx) * h01 + fx * h11);
}

bool Terrain::intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max, double& t_hit,
                        Eigen::Vector3d& normal) const {
  // Restrict the ray to the ground's xy rectangle and to the slab of heights it spans.
  double t0 = 0.0, t1 = t_max;
  for (int a = 0; a < 2; ++a) {
    const double lo = spec_.min[a], hi = spec_.max[a];
    if (std::fabs(d[a]) < 1e-12) {
      if (o[a] < lo || o[a] > hi) return false;
    } else {
      double ta = (lo - o[a]) / d[a], tb = (hi - o[a]) / d[a];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
    }
  }
  if (d.z() < 0.0) {
    t0 = std::max(t0, (o.z() - max_h_) / -d.z());
    t1 = std::min(t1, (o.z() - min_h_) / -d.z());
  } else if (o.z() > max_h_) {
    return false;
  } else if (d.z() > 0.0) {
    t1 = std::min(t1, (max_h_ - o.z()) / d.z());
  }
  if (t0 > t1) return false;

  // Walk the tiles under the ray (2D DDA) and search only those it does not pass above.
  const double tile = kTile * spec_.cell;
  const Eigen::Vector3d p0 = o + t0 * d;
  int ix = std::clamp(static_cast<int>((p0.x() - spec_.min.x()) / tile), 0, tiles_x_ - 1);
  int iy = std::clamp(static_cast<int>((p0.y() - spec_.min.y()) / tile), 0, tiles_y_ - 1);
  const int step_x = d.x() > 0.0 ? 1 : -1, step_y = d.y() > 0.0 ? 1 : -1;
  const double inf = std::numeric_limits<double>::infinity();
  auto boundary = [&](int i, double lo, double dir, double origin) {
    if (std::fabs(dir) < 1e-12) return inf;
    return (lo + (dir > 0.0 ? i + 1 : i) * tile - origin) / dir;
  };
  double next_x = boundary(ix, spec_.min.x(), d.x(), o.x()), next_y = boundary(iy, spec_.min.y(), d.y(), o.y());
  const double delta_x = std::fabs(d.x()) < 1e-12 ? inf : tile / std::fabs(d.x());
  const double delta_y = std::fabs(d.y()) < 1e-12 ? inf : tile / std::fabs(d.y());
  double t = t0;
  for (;;) {
    const double t_exit = std::min({next_x, next_y, t1});
    const std::size_t k = static_cast<std::size_t>(iy) * tiles_x_ + ix;
    const double z_low = o.z() + (d.z() < 0.0 ? t_exit : t) * d.z();
    if (z_low <= tile_max_[k] && march(o, d, t, t_exit, tile_slope_[k], t_hit)) {
      Eigen::Vector2d g;
      grid_height(o.x() + t_hit * d.x(), o.y() + t_hit * d.y(), &g);
      normal = Eigen::Vector3d(-g.x(), -g.y(), 1.0).normalized();
      return true;
    }
    if (t_exit >= t1) return false;
    if (next_x < next_y) {
      ix += step_x;
      t = next_x;
      next_x += delta_x;
    } else {
      iy += step_y;
      t = next_y;
      next_y += delta_y;
    }
    if (ix < 0 || iy < 0 || ix >= tiles_x_ || iy >= tiles_y_) return false;
  }
}

bool Terrain::march(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double ta, double tb, double slope_bound,
                    double& t_hit) const {
  // f(t) = height above ground along the ray falls at most `rate` per metre here: steps of
  // f / rate never jump over the surface.
  const double rate = std::max(-d.z(), 0.0) + slope_bound * std::hypot(d.x(), d.y());
  if (rate < 1e-12) return false;
  auto f = [&](double t) { return o.z() + t * d.z() - grid_height(o.x() + t * d.x(), o.y() + t * d.y()); };
  double t = ta;
  double ft = f(t);
  if (ft <= 0.0) {  // already below: only a valid return if the ray entered from the side
    if (ta <= 0.0) return false;
    t_hit = ta;
    return true;
  }
  constexpr double kNear = 0.05, kTolerance = 1e-6;
  while (t <= tb) {
    if (ft < kNear) {
      // Close to the surface: Newton on the bilinear surface converges in a few steps.
      double tn = t, fn = ft;
      for (int k = 0; k < 8; ++k) {
        Eigen::Vector2d g;
        grid_height(o.x() + tn * d.x(), o.y() + tn * d.y(), &g);
        const double slope = d.z() - g.x() * d.x() - g.y() * d.y();
        if (slope > -1e-9) break;  // not descending towards the surface here
        tn -= fn / slope;
        fn = f(tn);
        if (std::fabs(fn) < kTolerance) {
          if (tn >= t - 1e-9 && tn <= tb) {
            t_hit = tn;
            return true;
          }
          break;
        }
      }
    }
    const double t_next = t + std::max(ft / rate, 1e-3);
    if (t_next > tb) return false;
    const double f_next = f(t_next);
    if (f_next <= 0.0) {  // crossed (only possible through the minimum step): bisect
      double lo = t, hi = t_next;
      for (int k = 0; k < 40; ++k) {
        const double mid = 0.5 * (lo + hi);
        (f(mid) > 0.0 ? lo : hi) = mid;
      }
      t_hit = hi;
      return true;
    }
    t = t_next;
    ft = f_next;
  }
  return false;
}

}  // namespace colrio::sim
