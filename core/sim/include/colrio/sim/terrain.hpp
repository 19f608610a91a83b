#pragma once
// Ground as a smooth height field z = h(x, y) over a rectangle: a base plane with a gentle slope,
// Gaussian bumps and long sinusoidal waves. Vehicles use the analytic h with its gradient and
// Hessian (exact derivatives for the IMU); rays use a bilinear grid sampled from it (fast, and
// within a millimetre of h for features much wider than the cell).
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Core>

namespace colrio::sim {

/// A ray o + t d prepared for walking square grids in xy: 1 / d, so that steps need no division.
/// Refers to o and d, which must outlive it.
struct GridRay {
  GridRay(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction) : o(origin), d(direction) {
    for (int a = 0; a < 3; ++a) parallel[a] = std::fabs(d[a]) < 1e-12, inv_d[a] = parallel[a] ? 0.0 : 1.0 / d[a];
    inv_dz = d.z() != 0.0 ? 1.0 / d.z() : 0.0;
  }
  /// Narrows [ta, tb] to where the ray is inside the box [lo, hi]; false if that is empty.
  bool clip_box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double& ta, double& tb) const {
    for (int a = 0; a < 3; ++a) {
      if (parallel[a]) {
        if (o[a] < lo[a] || o[a] > hi[a]) return false;
        continue;
      }
      const double t_lo = (lo[a] - o[a]) * inv_d[a], t_hi = (hi[a] - o[a]) * inv_d[a];
      ta = std::max(ta, std::min(t_lo, t_hi));
      tb = std::min(tb, std::max(t_lo, t_hi));
    }
    return ta <= tb;
  }
  /// Narrows [ta, tb] to where the ray is at or below `height`; false if that is empty.
  bool clip_below(double height, double& ta, double& tb) const {
    if (d.z() < 0.0) {
      ta = std::max(ta, (height - o.z()) * inv_dz);
    } else if (d.z() > 0.0) {
      tb = std::min(tb, (height - o.z()) * inv_dz);
    } else if (o.z() > height) {
      return false;
    }
    return ta <= tb;
  }
  /// True if the ray stays above `height` or below `low` for t in [ta, tb].
  bool misses(double low, double height, double ta, double tb) const {
    const double z_a = o.z() + ta * d.z(), z_b = o.z() + tb * d.z();
    return std::min(z_a, z_b) > height || std::max(z_a, z_b) < low;
  }

  const Eigen::Vector3d& o;
  const Eigen::Vector3d& d;
  bool parallel[3];  // |d| below 1e-12 along x, y, z
  double inv_d[3];    // 1 / d, 0 where parallel
  double inv_dz;      // 1 / d.z unless d.z = 0
};

/// Cells [i0, i1] x [j0, j1] (i0, j0 >= 0) of a square grid of spacing `size` whose cell (0, 0)
/// starts at `origin`.
struct CellRange {
  Eigen::Vector2d origin;
  double size, inv_size;
  int i0, i1, j0, j1;
};

/// Calls visit(i, j, t_in, t_out) for the cells of `range` that the ray crosses for t in [ta, tb],
/// nearest first (a 2D DDA), until visit returns true; returns whether it did.
template <class Visit>
bool walk_cells(const CellRange& range, const GridRay& ray, double ta, double tb, Visit&& visit) {
  const double inf = std::numeric_limits<double>::infinity();
  int cell[2], step[2];
  const int lo[2] = {range.i0, range.j0}, hi[2] = {range.i1, range.j1};
  double next[2], delta[2];
  for (int a = 0; a < 2; ++a) {
    // Clamped first, so truncation is floor (lo >= 0) and cannot overflow.
    const double p = (ray.o[a] + ta * ray.d[a] - range.origin[a]) * range.inv_size;
    cell[a] = static_cast<int>(std::clamp(p, static_cast<double>(lo[a]), static_cast<double>(hi[a])));
    step[a] = ray.d[a] > 0.0 ? 1 : -1;
    if (ray.parallel[a]) {
      next[a] = delta[a] = inf;
    } else {
      next[a] = (range.origin[a] + (cell[a] + (step[a] > 0 ? 1 : 0)) * range.size - ray.o[a]) * ray.inv_d[a];
      delta[a] = range.size * std::fabs(ray.inv_d[a]);
    }
  }
  double t_in = ta;
  for (;;) {
    const int a = next[0] < next[1] ? 0 : 1;  // the axis whose boundary comes first
    const double t_out = std::max(t_in, std::min(next[a], tb));
    if (visit(cell[0], cell[1], t_in, t_out)) return true;
    if (t_out >= tb) return false;
    cell[a] += step[a];
    if (cell[a] < lo[a] || cell[a] > hi[a]) return false;
    t_in = t_out;
    next[a] += delta[a];
  }
}

struct TerrainBump {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double height = 0.0;  ///< metres at the centre (negative: a dip)
  double radius = 1.0;  ///< Gaussian sigma, metres
};

struct TerrainWave {
  double amplitude = 0.0;   ///< metres
  double wavelength = 1.0;  ///< metres
  double direction = 0.0;   ///< radians, direction of travel in the xy plane
  double phase = 0.0;       ///< radians
};

struct TerrainSpec {
  Eigen::Vector2d min = Eigen::Vector2d(-100, -100);  ///< xy extent of the ground
  Eigen::Vector2d max = Eigen::Vector2d(100, 100);
  double base_height = 0.0;
  Eigen::Vector2d slope = Eigen::Vector2d::Zero();  ///< dh/dx, dh/dy of the base plane
  std::vector<TerrainBump> bumps;
  std::vector<TerrainWave> waves;
  double reflectance = 0.3;
  double cell = 0.5;  ///< grid spacing for ray casting, metres
};

struct TerrainDerivatives {
  double h = 0.0;
  Eigen::Vector2d gradient = Eigen::Vector2d::Zero();
  Eigen::Matrix2d hessian = Eigen::Matrix2d::Zero();
};

class Terrain {
 public:
  explicit Terrain(const TerrainSpec& spec);

  const TerrainSpec& spec() const { return spec_; }
  bool contains(double x, double y) const;
  /// Analytic height and its first and second derivatives.
  TerrainDerivatives derivatives(double x, double y) const;
  double height(double x, double y) const { return derivatives(x, y).h; }
  /// Height of the ray-casting surface (bilinear in the grid).
  double grid_height(double x, double y) const;

  /// First intersection of o + t d (|d| = 1) with the ray-casting surface for t in [0, t_max]; on
  /// success sets t and the unit surface normal. A ray that starts under the surface hits at once
  /// (t = 0, or where it enters the ground's rectangle).
  bool intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max, double& t,
                 Eigen::Vector3d& normal) const;
  /// The same for a ray already prepared (World::cast shares it with its own grid).
  bool intersect(const GridRay& ray, double t_max, double& t, Eigen::Vector3d& normal) const;

 private:
  // Exact first crossing of the ray into the bilinear patch of cell (i, j) for t in [ta, tb].
  bool intersect_cell(int i, int j, const GridRay& ray, double ta, double tb, double& t_hit,
                      Eigen::Vector3d& normal) const;

  TerrainSpec spec_;
  double inv_cell_ = 2.0;
  int nx_ = 0, ny_ = 0;
  std::vector<float> heights_;  // row-major, ny_ rows of nx_ nodes
  double min_h_ = 0.0, max_h_ = 0.0;
  // Highest node of every tile of kTile x kTile cells, and of every block of kBlock x kBlock
  // tiles: a ray is walked block by block, then tile by tile and cell by cell only where it
  // does not pass above.
  static constexpr int kTile = 8, kBlock = 8;
  int tiles_x_ = 0, tiles_y_ = 0, blocks_x_ = 0, blocks_y_ = 0;
  std::vector<float> tile_max_, block_max_;
};

}  // namespace colrio::sim
