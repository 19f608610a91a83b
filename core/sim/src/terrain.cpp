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
  inv_cell_ = 1.0 / spec.cell;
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
  // Cells are [0, nx_ - 1) x [0, ny_ - 1); tile (I, J) holds cells [kTile I, kTile I + kTile) and
  // block (I, J) tiles [kBlock I, kBlock I + kBlock), cut at the last cell or tile.
  tiles_x_ = (nx_ - 2) / kTile + 1;
  tiles_y_ = (ny_ - 2) / kTile + 1;
  blocks_x_ = (tiles_x_ - 1) / kBlock + 1;
  blocks_y_ = (tiles_y_ - 1) / kBlock + 1;
  constexpr float kLow = -std::numeric_limits<float>::infinity();
  tile_max_.assign(static_cast<std::size_t>(tiles_x_) * tiles_y_, kLow);
  block_max_.assign(static_cast<std::size_t>(blocks_x_) * blocks_y_, kLow);
  for (int j = 0; j + 1 < ny_; ++j)
    for (int i = 0; i + 1 < nx_; ++i) {
      // A bilinear patch lies between its lowest and highest corner.
      const std::size_t k = static_cast<std::size_t>(j) * nx_ + i;
      const float top = std::max({heights_[k], heights_[k + 1], heights_[k + nx_], heights_[k + nx_ + 1]});
      float& tile = tile_max_[static_cast<std::size_t>(j / kTile) * tiles_x_ + i / kTile];
      float& block = block_max_[static_cast<std::size_t>(j / kTile / kBlock) * blocks_x_ + i / kTile / kBlock];
      tile = std::max(tile, top);
      block = std::max(block, top);
    }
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

double Terrain::grid_height(double x, double y) const {
  const double u = std::clamp((x - spec_.min.x()) * inv_cell_, 0.0, nx_ - 1.000001);
  const double v = std::clamp((y - spec_.min.y()) * inv_cell_, 0.0, ny_ - 1.000001);
  const int i = static_cast<int>(u), j = static_cast<int>(v);
  const double fx = u - i, fy = v - j;
  const float* h = &heights_[static_cast<std::size_t>(j) * nx_ + i];
  const double h00 = h[0], h10 = h[1], h01 = h[nx_], h11 = h[nx_ + 1];
  return (1.0 - fy) * ((1.0 - fx) * h00 + fx * h10) + fy * ((1.0 - fx) * h01 + fx * h11);
}

bool Terrain::intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max, double& t_hit,
                        Eigen::Vector3d& normal) const {
  return intersect(GridRay(o, d), t_max, t_hit, normal);
}

bool Terrain::intersect(const GridRay& ray, double t_max, double& t_hit, Eigen::Vector3d& normal) const {
  // Restrict the ray to the ground's xy rectangle and to the slab of heights it spans. A ray going
  // up is not clipped from below: one that starts under the ground stops at once.
  const Eigen::Vector3d& o = ray.o;
  const Eigen::Vector3d& d = ray.d;
  double t0 = 0.0, t1 = t_max;
  if (d.z() < 0.0) {
    if (!ray.clip_box(Eigen::Vector3d(spec_.min.x(), spec_.min.y(), min_h_),
                      Eigen::Vector3d(spec_.max.x(), spec_.max.y(), max_h_), t0, t1))
      return false;
  } else {
    if (o.z() > max_h_) return false;
    if (!ray.clip_box(Eigen::Vector3d(spec_.min.x(), spec_.min.y(), -std::numeric_limits<double>::infinity()),
                      Eigen::Vector3d(spec_.max.x(), spec_.max.y(), max_h_), t0, t1))
      return false;
  }

  // Blocks, then tiles, then cells, each level walked only over the part of the ray that is not
  // above its highest node (a short stretch near the hit for a ray going down).
  const double tile_size = kTile * spec_.cell, block_size = kBlock * tile_size;
  const CellRange blocks{spec_.min, block_size, 1.0 / block_size, 0, blocks_x_ - 1, 0, blocks_y_ - 1};
  return walk_cells(blocks, ray, t0, t1, [&](int bi, int bj, double ta, double tb) {
    if (!ray.clip_below(block_max_[static_cast<std::size_t>(bj) * blocks_x_ + bi], ta, tb)) return false;
    const CellRange tiles{spec_.min, tile_size, 1.0 / tile_size,
                          bi * kBlock, std::min(bi * kBlock + kBlock, tiles_x_) - 1,
                          bj * kBlock, std::min(bj * kBlock + kBlock, tiles_y_) - 1};
    return walk_cells(tiles, ray, ta, tb, [&](int ti, int tj, double tc, double td) {
      if (!ray.clip_below(tile_max_[static_cast<std::size_t>(tj) * tiles_x_ + ti], tc, td)) return false;
      const CellRange cells{spec_.min, spec_.cell, inv_cell_,
                            ti * kTile, std::min(ti * kTile + kTile, nx_ - 1) - 1,
                            tj * kTile, std::min(tj * kTile + kTile, ny_ - 1) - 1};
      return walk_cells(cells, ray, tc, td, [&](int i, int j, double te, double tf) {
        return intersect_cell(i, j, ray, te, tf, t_hit, normal);
      });
    });
  });
}

bool Terrain::intersect_cell(int i, int j, const GridRay& ray, double ta, double tb, double& t_hit,
                             Eigen::Vector3d& normal) const {
  const float* h = &heights_[static_cast<std::size_t>(j) * nx_ + i];
  const double h00 = h[0], h10 = h[1], h01 = h[nx_], h11 = h[nx_ + 1];
  if (!ray.clip_below(std::max({h00, h10, h01, h11}), ta, tb)) return false;
  // In cell coordinates (u, v) in [0, 1]^2 the patch is h00 + e u + f v + g u v. Along the ray,
  // u = u0 + a s and v = v0 + b s with s = t - ta, so height above the patch is the quadratic
  // c0 + c1 s + c2 s^2, positive where the ray is above.
  const double e = h10 - h00, f = h01 - h00, g = h00 - h10 - h01 + h11;
  const Eigen::Vector3d& o = ray.o;
  const Eigen::Vector3d& d = ray.d;
  const double u0 = (o.x() + ta * d.x() - spec_.min.x()) * inv_cell_ - i;
  const double v0 = (o.y() + ta * d.y() - spec_.min.y()) * inv_cell_ - j;
  const double a = d.x() * inv_cell_, b = d.y() * inv_cell_;
  const double c0 = o.z() + ta * d.z() - (h00 + e * u0 + f * v0 + g * u0 * v0);
  const double c1 = d.z() - (e * a + f * b + g * (u0 * b + v0 * a));
  const double c2 = -g * a * b;
  double s;
  if (c0 <= 0.0) {  // already under the surface: the ray starts in the ground or enters it from the side
    s = 0.0;
  } else {
    const double disc = c1 * c1 - 4.0 * c2 * c0;
    if (disc < 0.0) return false;
    // Both roots without cancellation (q = 0 only if c1 = c2 = 0: level over a plane, no root);
    // the first root in [0, tb - ta] is where the ray goes under.
    const double q = -0.5 * (c1 + std::copysign(std::sqrt(disc), c1));
    const double r1 = c0 / q, r2 = c2 != 0.0 ? q / c2 : -1.0;
    const double s_max = tb - ta;
    s = std::numeric_limits<double>::infinity();
    for (double r : {r1, r2})
      if (r >= 0.0 && r <= s_max) s = std::min(s, r);
    if (s > s_max) return false;
  }
  t_hit = ta + s;
  const double u = u0 + a * s, v = v0 + b * s;
  normal = Eigen::Vector3d(-(e + g * v) * inv_cell_, -(f + g * u) * inv_cell_, 1.0).normalized();
  return true;
}

}  // namespace colrio::sim
