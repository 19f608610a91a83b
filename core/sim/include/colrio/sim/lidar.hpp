#pragma once
// Spinning multi-beam LiDAR (VLP-16 by default). Column c of a sweep fires at
// stamp + c / (rate * columns), laser r of that column another r * firing_interval later, and every
// ray is cast from the sensor pose at its own firing time, so motion during the sweep distorts the
// cloud exactly as on a real sensor. A ray that enters a porous primitive (a tree's crown) returns
// after an exponential distance with its mean free path, or passes through; moving objects are
// seen where they are at the ray's time.
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "colrio/io/dataset.hpp"
#include "colrio/sim/movers.hpp"
#include "colrio/sim/random.hpp"
#include "colrio/sim/trajectory.hpp"
#include "colrio/sim/world.hpp"

namespace colrio::sim {

struct LidarConfig {
  io::LidarInfo info;  ///< rings, columns, rate, elevation span, ranges, range noise, dropout
  double firing_interval = 2.304e-6;  ///< s between consecutive lasers of one column
  double intensity_noise = 2.0;       ///< intensity units (0..255), one sigma
  double intensity_falloff = 80.0;    ///< m: intensity scales by 1 / (1 + (range / falloff)^2)
};

class LidarSimulator {
 public:
  LidarSimulator(const LidarConfig& config, const Eigen::Isometry3d& body_T_lidar);

  const LidarConfig& config() const { return config_; }
  double period() const { return 1.0 / config_.info.rate_hz; }
  /// Unit direction of (ring, column) in the LiDAR frame; column 0 looks along +x, the head turns
  /// clockwise seen from above (as Velodyne sensors do).
  const Eigen::Vector3d& direction(int ring, int column) const {
    return directions_[static_cast<std::size_t>(column) * config_.info.rings + ring];
  }

  /// Renders the sweep whose first firing is at `stamp` into `frame` (buffers are reused).
  /// Points are in the LiDAR frame at their own firing time. `movers` may be null.
  void render(const World& world, const Trajectory& trajectory, double stamp, Rng& rng, io::LidarFrame& frame,
              const Movers* movers = nullptr) const;

 private:
  LidarConfig config_;
  Eigen::Isometry3d body_T_lidar_;
  std::vector<Eigen::Vector3d> directions_;  // column-major: all rings of column 0 first
};

}  // namespace colrio::sim
