// colrio_sim: renders a scenario (deploy/scenarios/*.yaml) into a dataset directory
// (docs/DATASET.md): per robot IMU, LiDAR and UWB streams, ground truth, and dataset.yaml.
#include <chrono>
#include <cstdio>
#include <exception>
#include <thread>

#include <unistd.h>

#include <CLI/CLI.hpp>

#include "colrio/sim/scenario.hpp"
#include "colrio/sim/simulator.hpp"

int main(int argc, char** argv) {
  CLI::App app{"colrio_sim: simulate LiDAR, IMU, UWB and ground truth for a multi-robot scenario.\n"
               "Same scenario and seed give a byte-identical dataset; --seed changes the noise, not the world."};
  std::string scenario_path, out_dir;
  std::uint64_t seed = 0;
  double duration = 0.0;
  int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  bool quiet = false;
  app.add_option("--scenario", scenario_path, "scenario YAML file (deploy/scenarios/NAME.yaml)")->required();
  app.add_option("--out", out_dir, "output dataset directory (created if missing; files are overwritten)")->required();
  auto* seed_opt = app.add_option("--seed", seed, "noise seed (default: the scenario's seed)");
  auto* duration_opt =
      app.add_option("--duration", duration, "seconds of data from t=0 (default: until every robot has stopped)")
          ->check(CLI::PositiveNumber);
  app.add_option("--threads", threads, "LiDAR rendering threads (output does not depend on it)")
      ->check(CLI::Range(1, 256));
  app.add_flag("--quiet", quiet, "no progress on stderr");
  CLI11_PARSE(app, argc, argv);

  try {
    const auto start = std::chrono::steady_clock::now();
    colrio::sim::Simulation sim(colrio::sim::load_scenario(scenario_path));
    colrio::sim::SimulationOptions options;
    if (*seed_opt) options.seed = seed;
    if (*duration_opt) options.duration = duration;
    options.threads = threads;
    const double total = options.duration.value_or(sim.default_duration());
    if (!quiet) {
      std::fprintf(stderr, "colrio_sim: scenario '%s': %zu robots, %zu primitives, %.1f s of data -> %s\n",
                   sim.scenario().name.c_str(), sim.robot_count(), sim.world().primitives().size(), total,
                   out_dir.c_str());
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
  } catch (const std::exception& e) {
    std::fprintf(stderr, "colrio_sim: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
