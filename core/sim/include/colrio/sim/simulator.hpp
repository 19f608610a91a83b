#pragma once
// Turns a Scenario into a dataset directory (docs/DATASET.md). LiDAR frames are rendered by a
// pool of worker threads and written in order by the calling thread; every frame has its own
// random stream keyed by (seed, robot, frame), so the bytes do not depend on the thread count.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "colrio/io/dataset.hpp"
#include "colrio/sim/lidar.hpp"
#include "colrio/sim/movers.hpp"
#include "colrio/sim/scenario.hpp"
#include "colrio/sim/trajectory.hpp"
#include "colrio/sim/uwb.hpp"
#include "colrio/sim/world.hpp"

namespace colrio::sim {

struct SimulationOptions {
  std::optional<std::uint64_t> seed;  ///< noise seed; default: the scenario's
  std::optional<double> duration;     ///< seconds of data from t = 0; default: scenario or all robots stopped
  int threads = 2;                    ///< LiDAR rendering threads
  /// Called now and then from the writing thread with the fraction done (0..1).
  std::function<void(double fraction)> progress;
};

struct DatasetSummary {
  double duration = 0.0;
  std::uint64_t imu_samples = 0, lidar_frames = 0, lidar_points = 0, uwb_ranges = 0, nlos_ranges = 0;
  std::vector<double> path_length;  ///< metres per robot within the duration
};

class Simulation {
 public:
  explicit Simulation(Scenario scenario);
  Simulation(const Simulation&) = delete;
  Simulation& operator=(const Simulation&) = delete;

  const Scenario& scenario() const { return scenario_; }
  const World& world() const { return world_; }
  const Movers& movers() const { return movers_; }
  std::size_t robot_count() const { return trajectories_.size(); }
  const Trajectory& trajectory(std::size_t robot) const { return trajectories_[robot]; }
  const LidarSimulator& lidar(std::size_t robot) const { return lidars_[robot]; }
  /// Default end of the data: the scenario's duration, else when the last robot has stopped.
  double default_duration() const;

  /// Renders LiDAR frame `k` of robot index `robot` (stamp k / rate; the sweep itself starts
  /// Realism::lidar_time_offset later) with its own noise stream.
  void render_frame(std::size_t robot, std::uint64_t k, std::uint64_t seed, io::LidarFrame& frame) const;
  /// The UWB radios of every robot (index = robot index) in this world, movers included.
  UwbSimulator uwb(std::uint64_t seed) const;
  io::DatasetMetadata metadata(std::uint64_t seed, double duration) const;
  /// Writes the whole dataset into `dir` (created if needed). Throws on any I/O or model error.
  DatasetSummary write_dataset(const std::filesystem::path& dir, const SimulationOptions& options) const;

 private:
  Scenario scenario_;
  World world_;
  Movers movers_;
  std::vector<Trajectory> trajectories_;
  std::vector<LidarSimulator> lidars_;
};

}  // namespace colrio::sim
