#pragma once
// A static world of solid primitives over a terrain. Primitives are binned into a uniform grid of
// columns over xy: a ray visits the columns it crosses, nearest first, tests only what they hold
// and stops at the first column that contains its hit, so its cost follows its length, not the
// number of buildings, trees and rings.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "colrio/sim/terrain.hpp"

namespace colrio::sim {

enum class Shape : std::uint8_t {
  Box,       ///< half extents in `size`
  Cylinder,  ///< size = (radius, half length, -), axis = local z
  Sphere,    ///< size = (radius, -, -)
  Torus,     ///< size = (major radius, minor radius, -), axis = local z
};

struct Primitive {
  Shape shape = Shape::Box;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  ///< world_T_local
  Eigen::Vector3d size = Eigen::Vector3d::Ones();
  double reflectance = 0.5;  ///< diffuse reflectance in [0, 1]
  /// m; 0 = solid. A porous sphere (a tree's crown) is what cast() reports when a ray enters it;
  /// the LiDAR then draws how deep the ray goes (LidarSimulator::render).
  double mean_free_path = 0.0;
  std::string name;  ///< for error messages ("building_3")
};

struct Hit {
  static constexpr int kGround = -1;  ///< `primitive` of a ground hit
  static constexpr int kNothing = -2;  ///< a cast() hint for "the previous ray hit nothing"

  double t = 0.0;                                ///< distance along the unit ray
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< unit, facing the ray origin side
  double reflectance = 0.0;
  int primitive = kGround;  ///< index into World::primitives(), kGround for the ground
};

class World {
 public:
  World(Terrain terrain, std::vector<Primitive> primitives);

  const Terrain& terrain() const { return terrain_; }
  const std::vector<Primitive>& primitives() const { return primitives_; }

  /// Nearest hit of o + t d (|d| = 1) for t in (0, t_max]. `hint` is what the previous ray hit (a
  /// primitive, Hit::kGround or Hit::kNothing): it is tested first, and a close hit found early
  /// prunes the rest of the search. The hint changes the cost, not the result (but for which of
  /// two surfaces touching at the hit point is reported).
  std::optional<Hit> cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                          int hint = Hit::kNothing) const;
  /// True if the open segment from a to b touches any primitive or passes below the ground.
  bool blocked(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const;
  /// Index of the first primitive hit by the segment, -1 for ground, nullopt if clear.
  std::optional<int> first_blocker(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const;

  /// Distance along o + t d (|d| = 1) at which the ray leaves porous primitive `index` (a sphere).
  double exit_distance(int index, const Eigen::Vector3d& o, const Eigen::Vector3d& d) const;

  /// Axis-aligned bounds of a primitive in the world frame.
  static Eigen::AlignedBox3d bounds(const Primitive& p);
  /// Nearest hit of o + t d (|d| = 1) with `p` alone for t in (0, t_max], into `hit` (its
  /// `primitive` left as it was): for primitives that are not part of a world (moving ones).
  static bool intersect(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                        Hit& hit);

 private:
  struct Local {  // precomputed inverse pose of a primitive
    Eigen::Matrix3d R_lw;
    Eigen::Vector3d t_lw;
  };
  struct Column {  // vertical extent of what a grid column holds, for rays passing above or below
    double z_lo, z_hi;
  };

  bool intersect_ground(const GridRay& ray, Hit& hit) const;
  bool intersect_primitive(int index, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                           Hit& hit) const;
  void build_grid();

  Terrain terrain_;
  std::vector<Primitive> primitives_;
  std::vector<Local> local_;
  Eigen::AlignedBox3d grid_box_;  // bounds of all primitives
  CellRange grid_{};
  std::vector<Column> columns_;               // row-major, grid_.j1 + 1 rows of grid_.i1 + 1
  std::vector<std::uint32_t> column_start_;  // primitives of column k: items_[start[k], start[k + 1])
  std::vector<std::uint32_t> items_;
};

}  // namespace colrio::sim
