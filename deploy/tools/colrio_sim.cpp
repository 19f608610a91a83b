// colrio_sim: renders a scenario (deploy/scenarios/*.yaml) into a dataset directory
// (docs/DATASET.md): per robot IMU, LiDAR and UWB streams, ground truth, and dataset.yaml; with
// --rosbag2 / --rosbag1 also the bag a real robot team would have recorded (bag/dataset_export.hpp).
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <thread>

#include <unistd.h>

#include <CLI/CLI.hpp>

#include "colrio/bag/dataset_export.hpp"
#include "colrio/sim/scenario.hpp"
#include "colrio/sim/simulator.hpp"

namespace {

/// The export's progress: a live line on a terminal, a line per 10% in a log (as the LiDAR frames').
std::function<void(double)> progress_line(const char* what, std::chrono::steady_clock::time_point start) {
  const bool tty = isatty(fileno(stderr));
  return [what, start, tty, last = -1](double fraction) mutable {
    const int percent = static_cast<int>(100.0 * fraction);
    if (percent / (tty ? 1 : 10) == last / (tty ? 1 : 10)) return;
    last = percent;
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::fprintf(stderr, "%scolrio_sim: %s %3d%% (%.0f s)%s", tty ? "\r" : "", what, percent, s,
                 tty && percent < 100 ? "" : "\n");
  };
}

std::uintmax_t size_on_disk(const std::filesystem::path& path) {
  if (!std::filesystem::is_directory(path)) return std::filesystem::file_size(path);
  std::uintmax_t bytes = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(path))
    if (entry.is_regular_file()) bytes += entry.file_size();
  return bytes;
}

/// Exports the dataset just written as a bag (rosbag2 directory or ROS 1 file).
void export_bag(const std::string& dataset_dir, const std::string& bag, bool ros1, bool quiet) {
  const auto start = std::chrono::steady_clock::now();
  colrio::bag::ExportOptions options;  // the whole dataset, every robot
  if (!quiet) options.progress = progress_line(ros1 ? "ROS 1 bag" : "rosbag2", start);
  const auto summary = ros1 ? colrio::bag::export_rosbag1(dataset_dir, bag, options)
                            : colrio::bag::export_rosbag2(dataset_dir, bag, options);
  if (quiet) return;
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::fprintf(stderr,
               "colrio_sim: wrote %s (%.1f MB: %llu clouds, %llu IMU, %llu radio messages with %llu ranges) in %.1f s;\n"
               "colrio_sim:   setup %s, ground truth %s\n",
               bag.c_str(), static_cast<double>(size_on_disk(bag)) / 1e6,
               static_cast<unsigned long long>(summary.lidar_messages),
               static_cast<unsigned long long>(summary.imu_messages),
               static_cast<unsigned long long>(summary.uwb_messages),
               static_cast<unsigned long long>(summary.uwb_ranges), s, summary.setup_file.c_str(),
               summary.ground_truth_dir.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"colrio_sim: simulate LiDAR, IMU, UWB and ground truth for a multi-robot scenario.\n"
               "Same scenario and seed give a byte-identical dataset; --seed changes the noise, not the world."};
  std::string scenario_path, out_dir;
  std::uint64_t seed = 0;
  double duration = 0.0;
  int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  bool quiet = false;
  std::string rosbag2_dir, rosbag1_file, realism;
  app.add_option("--scenario", scenario_path, "scenario YAML file (deploy/scenarios/NAME.yaml)")->required();
  auto* realism_opt = app.add_option("--realism", realism,
                                     "replaces the scenario's realism key with a preset: hard (clock offset, extrinsic "
                                     "and IMU errors, people and vehicles, porous crowns, vibration; docs/DATASET.md) "
                                     "or none")
                          ->check(CLI::IsMember({"hard", "none"}));
  app.add_option("--out", out_dir, "output dataset directory (created if missing; files are overwritten)")->required();
  auto* seed_opt = app.add_option("--seed", seed, "noise seed (default: the scenario's seed)");
  auto* duration_opt =
      app.add_option("--duration", duration, "seconds of data from t=0 (default: until every robot has stopped)")
          ->check(CLI::PositiveNumber);
  app.add_option("--threads", threads, "LiDAR rendering threads (output does not depend on it)")
      ->check(CLI::Range(1, 256));
  app.add_flag("--quiet", quiet, "no progress on stderr");
  app.add_option("--rosbag2", rosbag2_dir,
                 "also export the dataset as a rosbag2 sqlite3 bag in DIR (S3E topics /NAME/velodyne_points, "
                 "/NAME/imu/data, /NAME/nlink_linktrack_nodeframe2), with DIR/setup.yaml and DIR/ground_truth/");
  app.add_option("--rosbag1", rosbag1_file,
                 "also export the dataset as a ROS 1 bag FILE (same topics), with STEM.setup.yaml and "
                 "STEM_ground_truth/ beside it");
  CLI11_PARSE(app, argc, argv);

  try {
    const auto start = std::chrono::steady_clock::now();
    colrio::sim::Simulation sim(colrio::sim::load_scenario(
        scenario_path, *realism_opt ? std::optional<std::string>(realism) : std::nullopt));
    colrio::sim::SimulationOptions options;
    if (*seed_opt) options.seed = seed;
    if (*duration_opt) options.duration = duration;
    options.threads = threads;
    const double total = options.duration.value_or(sim.default_duration());
    if (!quiet) {
      std::fprintf(stderr, "colrio_sim: scenario '%s': %zu robots, %zu primitives, %.1f s of data -> %s\n",
                   sim.scenario().name.c_str(), sim.robot_count(), sim.world().primitives().size(), total,
                   out_dir.c_str());
      if (sim.scenario().movers_wanted > 0)
        std::fprintf(stderr, "colrio_sim: %zu of %zu moving people and vehicles placed%s\n", sim.movers().specs().size(),
                     sim.scenario().movers_wanted,
                     sim.movers().specs().size() < sim.scenario().movers_wanted
                         ? " (the others found no path clear of the robots' paths and the solids)"
                         : "");
      // A live line on a terminal, a line per 10% in a log.
      const bool tty = isatty(fileno(stderr));
      options.progress = [&, tty, last = -1](double fraction) mutable {
        const int percent = static_cast<int>(100.0 * fraction);
        if (percent / (tty ? 1 : 10) == last / (tty ? 1 : 10)) return;
        last = percent;
        const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::fprintf(stderr, "%scolrio_sim: LiDAR frames %3d%% (%.0f s)%s", tty ? "\r" : "", percent, s,
                     tty && percent < 100 ? "" : "\n");
      };
    }
    const auto summary = sim.write_dataset(out_dir, options);
    if (!quiet) {
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::fprintf(stderr,
                   "colrio_sim: wrote %llu LiDAR frames (%llu points), %llu IMU samples, %llu UWB ranges (%llu NLOS) "
                   "in %.1f s\n",
                   static_cast<unsigned long long>(summary.lidar_frames),
                   static_cast<unsigned long long>(summary.lidar_points),
                   static_cast<unsigned long long>(summary.imu_samples),
                   static_cast<unsigned long long>(summary.uwb_ranges),
                   static_cast<unsigned long long>(summary.nlos_ranges), s);
      for (std::size_t i = 0; i < summary.path_length.size(); ++i)
        std::fprintf(stderr, "colrio_sim:   %s: %.0f m\n", sim.scenario().robots[i].name.c_str(), summary.path_length[i]);
    }
    if (!rosbag2_dir.empty()) export_bag(out_dir, rosbag2_dir, false, quiet);
    if (!rosbag1_file.empty()) export_bag(out_dir, rosbag1_file, true, quiet);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "colrio_sim: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
