// colrio_bench sim --scenario FILE: cost of one LiDAR frame (one thread) and of the whole dataset.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <thread>
#include <vector>

#include <time.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "bench_command.hpp"
#include "colrio/sim/scenario.hpp"
#include "colrio/sim/simulator.hpp"

namespace {

using colrio::bench::median;

// CPU time of this thread: on a shared machine wall time also counts the time other processes ran.
double thread_cpu_ms() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

int run_sim(int argc, char** argv) {
  CLI::App app{"colrio_bench sim: median single-thread time of one LiDAR frame, and the time to write the whole "
               "dataset (or --duration seconds of it)"};
  std::string scenario_path, out_dir;
  int frames = 30;
  int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  double duration = 0.0;
  bool skip_dataset = false;
  app.add_option("--scenario", scenario_path, "scenario YAML")->required();
  app.add_option("--frames", frames, "frames to time, spread over the mission")->check(CLI::Range(1, 100000));
  app.add_option("--threads", threads, "threads for the dataset run")->check(CLI::Range(1, 256));
  app.add_option("--duration", duration, "seconds of dataset to write (default: all)")->check(CLI::NonNegativeNumber);
  app.add_option("--out", out_dir, "dataset directory (default: a temporary one, removed afterwards)");
  app.add_flag("--no-dataset", skip_dataset, "time frames only");
  CLI11_PARSE(app, argc, argv);

  return colrio::bench::run_and_print("sim", [&] {
    colrio::sim::Simulation sim(colrio::sim::load_scenario(scenario_path));
    const double total = duration > 0.0 ? duration : sim.default_duration();
    // Frames spread evenly over every robot's mission, rendered on this thread.
    std::vector<double> ms, cpu_ms;
    std::uint64_t points = 0;
    colrio::io::LidarFrame frame;
    for (int i = 0; i < frames; ++i) {
      const std::size_t robot = static_cast<std::size_t>(i) % sim.robot_count();
      const double period = sim.lidar(robot).period();
      const auto k = static_cast<std::uint64_t>((total / period - 1.0) * (i + 0.5) / frames);
      const auto t0 = std::chrono::steady_clock::now();
      const double c0 = thread_cpu_ms();
      sim.render_frame(robot, k, 1, frame);
      cpu_ms.push_back(thread_cpu_ms() - c0);
      ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      points += frame.cloud.size();
    }
    nlohmann::json out;
    out["scenario"] = sim.scenario().name;
    out["primitives"] = sim.world().primitives().size();
    out["frame_ms_median"] = median(ms);
    out["frame_cpu_ms_median"] = median(cpu_ms);
    out["frame_ms_max"] = *std::max_element(ms.begin(), ms.end());
    out["frame_points_mean"] = static_cast<double>(points) / frames;
    out["frames_timed"] = frames;
    if (!skip_dataset) {
      const bool temporary = out_dir.empty();
      const auto dir = temporary ? std::filesystem::temp_directory_path() /
                                       ("colrio_bench_sim_" + std::to_string(std::chrono::steady_clock::now()
                                                                                 .time_since_epoch()
                                                                                 .count()))
                                 : std::filesystem::path(out_dir);
      colrio::sim::SimulationOptions options;
      options.threads = threads;
      if (duration > 0.0) options.duration = duration;
      const auto t0 = std::chrono::steady_clock::now();
      const auto summary = sim.write_dataset(dir, options);
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::uintmax_t bytes = 0;
      for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
        if (e.is_regular_file()) bytes += e.file_size();
      if (temporary) std::filesystem::remove_all(dir);
      out["dataset_s"] = seconds;
      out["dataset_threads"] = threads;
      out["dataset_duration_s"] = summary.duration;
      out["dataset_frames"] = summary.lidar_frames;
      out["dataset_bytes"] = bytes;
      out["uwb_ranges"] = summary.uwb_ranges;
      out["uwb_nlos"] = summary.nlos_ranges;
    }
    return out;
  });
}

}  // namespace

COLRIO_BENCH_COMMAND("sim", "simulator: one LiDAR frame (1 thread) and a whole dataset", run_sim);
