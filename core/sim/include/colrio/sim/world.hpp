#pragma once
// A static world of solid primitives over a terrain, with a bounding-volume hierarchy so that a
// ray costs O(log n) box tests however many buildings, trees and rings there are.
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
  std::string name;          ///< for error messages ("building_3")
};

struct Hit {
  double t = 0.0;                                ///< distance along the unit ray
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< unit, facing the ray origin side
  double reflectance = 0.0;
  int primitive = -1;  ///< index into World::primitives(), -1 for the ground
};

class World {
 public:
  World(Terrain terrain, std::vector<Primitive> primitives);

  const Terrain& terrain() const { return terrain_; }
  const std::vector<Primitive>& primitives() const { return primitives_; }

  /// Nearest hit of o + t d (|d| = 1) for t in (0, t_max]. `hint` is a primitive to test first
  /// (the previous ray's hit): a close hit found early prunes the hierarchy walk.
  std::optional<Hit> cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max, int hint = -1) const;
  /// True if the open segment from a to b touches any primitive or passes below the ground.
  bool blocked(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const;
  /// Index of the first primitive hit by the segment, -1 for ground, nullopt if clear.
  std::optional<int> first_blocker(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const;

  /// Axis-aligned bounds of a primitive in the world frame.
  static Eigen::AlignedBox3d bounds(const Primitive& p);

 private:
  struct Local {  // precomputed inverse pose of a primitive
    Eigen::Matrix3d R_lw;
    Eigen::Vector3d t_lw;
  };
  struct Node {  // flattened BVH; a leaf has count > 0 and children implied by `first`
    double lo[3], hi[3];
    std::uint32_t first;  ///< leaf: first index into order_; inner: index of the right child
    std::uint32_t count;  ///< 0 for inner nodes
  };

  bool intersect_primitive(int index, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                           Hit& hit) const;
  std::uint32_t build(std::uint32_t begin, std::uint32_t end, const std::vector<Eigen::AlignedBox3d>& boxes,
                      const std::vector<Eigen::Vector3d>& centers);

  Terrain terrain_;
  std::vector<Primitive> primitives_;
  std::vector<Local> local_;
  std::vector<Node> nodes_;
  std::vector<std::uint32_t> order_;
};

}  // namespace colrio::sim
