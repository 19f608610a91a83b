#pragma once
// People and vehicles moving about the world: boxes on the ground that walk or drive back and
// forth along their own straight paths at constant speed, facing where they go. The LiDAR sees
// them and they block UWB, at the time of each ray or range. They are few (tens), so every ray
// tests each of those within its reach.
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "colrio/sim/terrain.hpp"
#include "colrio/sim/world.hpp"

namespace colrio::sim {

struct MoverSpec {
  std::string name;             ///< "pedestrian_3", "vehicle_1"
  Eigen::Vector2d from, to;     ///< ends of its path, xy
  double speed = 1.0;           ///< m/s
  double phase = 0.0;           ///< m along the out-and-back path at t = 0
  Eigen::Vector3d size = Eigen::Vector3d(0.5, 0.5, 1.75);  ///< full extents: length, width, height
  double reflectance = 0.4;
};

class Movers {
 public:
  /// `terrain` must outlive this; each mover's box stands on it.
  Movers(const Terrain* terrain, std::vector<MoverSpec> specs);

  bool empty() const { return specs_.empty(); }
  const std::vector<MoverSpec>& specs() const { return specs_; }
  /// Mover `i` as a box primitive at time t.
  Primitive at(std::size_t i, double t) const;
  /// The movers whose path comes within `reach` of `origin` at any time (a sweep's few to test).
  void along_paths_near(const Eigen::Vector3d& origin, double reach, std::vector<std::size_t>& out) const;
  /// Of `candidates`, those whose box at time t may come within `reach` of `origin`, as primitives.
  void near(const Eigen::Vector3d& origin, double reach, double t, const std::vector<std::size_t>& candidates,
            std::vector<Primitive>& out) const;
  /// True if the segment a-b touches any mover at time t.
  bool blocked(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double t) const;

 private:
  const Terrain* terrain_;
  std::vector<MoverSpec> specs_;
};

/// Nearest hit of o + t d with any of `movers` closer than `best.t`; updates `best` and returns
/// whether one was found (best.primitive becomes Hit::kNothing: a mover is no world primitive).
bool nearest_mover_hit(const std::vector<Primitive>& movers, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                       Hit& best);

}  // namespace colrio::sim
