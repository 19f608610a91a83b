#pragma once
// Ground as a smooth height field z = h(x, y) over a rectangle: a base plane with a gentle slope,
// Gaussian bumps and long sinusoidal waves. Vehicles use the analytic h with its gradient and
// Hessian (exact derivatives for the IMU); rays use a bilinear grid sampled from it (fast, and
// within a millimetre of h for features much wider than the cell).
#include <vector>

#include <Eigen/Core>

namespace colrio::sim {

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

  /// First intersection of o + t d (|d| = 1) with the ground for t in [0, t_max]; on success sets
  /// t and the unit surface normal.
  bool intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max, double& t,
                 Eigen::Vector3d& normal) const;

 private:
  double grid_height(double x, double y, Eigen::Vector2d* gradient) const;
  // Searches [ta, tb] inside one tile, where the surface is below `slope_bound` in gradient.
  bool march(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double ta, double tb, double slope_bound,
             double& t_hit) const;

  TerrainSpec spec_;
  int nx_ = 0, ny_ = 0;
  std::vector<float> heights_;  // row-major, ny_ rows of nx_ nodes
  double min_h_ = 0.0, max_h_ = 0.0;
  // Tiles of kTile x kTile cells with their highest node and a bound on the surface gradient:
  // rays skip whole tiles they pass above, and march with the local (not global) slope bound.
  static constexpr int kTile = 8;
  int tiles_x_ = 0, tiles_y_ = 0;
  std::vector<float> tile_max_, tile_slope_;
};

}  // namespace colrio::sim
