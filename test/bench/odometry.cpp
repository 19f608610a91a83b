// colrio_bench odometry --dataset DIR --robot ID: the LiDAR-inertial odometry on one robot's
// streams, as fast as it runs: time per sweep, and accuracy against the dataset's ground truth.
#include <malloc.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "bench_command.hpp"
#include "colrio/eval/evaluation.hpp"
#include "colrio/io/dataset.hpp"
#include "colrio/odometry/lidar_inertial_odometry.hpp"

namespace {

using colrio::bench::median;
using colrio::bench::quantile;

// The odometry's memory as it drives: heap in use (mallinfo2) and resident set (/proc/self/statm).
struct MemorySample {
  std::size_t keyframes;
  std::uint64_t heap, rss;
};
std::uint64_t heap_bytes() {
  const struct mallinfo2 m = mallinfo2();
  return m.uordblks + m.hblkhd;
}
std::uint64_t rss_bytes() {
  std::ifstream statm("/proc/self/statm");
  std::uint64_t size = 0, resident = 0;
  statm >> size >> resident;
  return resident * static_cast<std::uint64_t>(sysconf(_SC_PAGESIZE));
}
// Every sample, and the growth per keyframe over the second half of them (least squares).
nlohmann::json memory_json(const std::vector<MemorySample>& samples) {
  nlohmann::json j{{"samples", nlohmann::json::array()}};
  for (const auto& s : samples) j["samples"].push_back({s.keyframes, s.heap, s.rss});
  const std::size_t first = samples.size() / 2;
  if (samples.size() - first < 2) return j;
  for (const char* what : {"heap", "rss"}) {
    double sx = 0, sy = 0, sxx = 0, sxy = 0, n = 0;
    for (std::size_t i = first; i < samples.size(); ++i) {
      const double x = static_cast<double>(samples[i].keyframes);
      const double y = static_cast<double>(std::string(what) == "heap" ? samples[i].heap : samples[i].rss);
      sx += x, sy += y, sxx += x * x, sxy += x * y, n += 1;
    }
    j[std::string(what) + "_bytes_per_keyframe"] = (n * sxy - sx * sy) / (n * sxx - sx * sx);
  }
  return j;
}

int run_odometry(int argc, char** argv) {
  CLI::App app{"colrio_bench odometry: LiDAR-inertial odometry of one robot of a dataset; time per sweep, "
               "ATE after SE(3) alignment and drift over 100 m segments"};
  std::string dataset;
  std::uint32_t robot_id = 0;
  bool no_intensity = false;
  double duration = 0.0;
  colrio::odometry::OdometryConfig config;
  std::string trajectory_out, frames_out;
  app.add_option("--dataset", dataset, "dataset directory (colrio_sim output)")->required();
  app.add_option("--robot", robot_id, "robot id")->required();
  app.add_flag("--no-intensity", no_intensity, "geometric correspondences only (the intensity stage off)");
  app.add_option("--duration", duration, "seconds of the run to process (default: all)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--voxel", config.scan_voxel, "scan resolution, metres")->check(CLI::PositiveNumber);
  app.add_option("--threads", config.gicp.num_threads, "GICP threads")->check(CLI::Range(1, 64));
  app.add_option("--max-correspondence", config.gicp.max_correspondence_distance, "GICP correspondence distance, metres")
      ->check(CLI::PositiveNumber);
  app.add_option("--max-fitness-ratio", config.gicp.max_fitness_ratio,
                 "GICP acceptance: inlier fitness at most this times the correspondence distance squared")
      ->check(CLI::PositiveNumber);
  app.add_option("--degenerate-sigma", config.degenerate_sigma,
                 "directions the registration constrains worse than this (m or rad) are left to the IMU")
      ->check(CLI::PositiveNumber);
  app.add_option("--information-scale", config.registration_information_scale,
                 "scale from the GICP Hessian to the registration's information")
      ->check(CLI::PositiveNumber);
  app.add_option("--gicp-iterations", config.gicp.max_iterations, "GICP passes before giving up")
      ->check(CLI::Range(1, 1000));
  app.add_option("--translation-epsilon", config.gicp.translation_epsilon, "GICP stops at a step below this, metres")
      ->check(CLI::PositiveNumber);
  app.add_option("--rotation-epsilon", config.gicp.rotation_epsilon, "GICP stops at a step below this, radians")
      ->check(CLI::PositiveNumber);
  app.add_option("--turn-bias-scale", config.turn_bias_scale,
                 "accelerometer bias freedom across turns, in initial bias sigmas (0: off)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--window", config.smoother.window, "keyframes in the fixed-lag smoother")->check(CLI::Range(2, 200));
  app.add_option("--resident-rebuilds", config.map.resident_rebuilds,
                 "local map: keyframes no rebuild merged for this many rebuilds go to disk (0: all in memory)");
  app.add_option("--trajectory", trajectory_out, "write the per-sweep odometry as TUM to this file");
  app.add_option("--frames", frames_out,
                 "write one CSV line per sweep (registration, fitness, correction against the IMU prediction)");
  CLI11_PARSE(app, argc, argv);
  config.gicp.use_intensity = !no_intensity;

  return colrio::bench::run_and_print("odometry", [&] {
    const colrio::io::DatasetReader reader(dataset);
    const colrio::io::RobotInfo& robot = reader.metadata().robot(robot_id);
    colrio::odometry::LidarInertialOdometry odometry(config, robot, reader.metadata().gravity);
    colrio::io::RobotEventStream events = reader.events(robot_id);

    std::vector<colrio::odometry::OdometryFrame> frames;
    std::FILE* frames_csv = nullptr;
    if (!frames_out.empty()) {
      frames_csv = std::fopen(frames_out.c_str(), "w");
      if (!frames_csv) throw std::runtime_error("cannot write " + frames_out);
      std::fprintf(frames_csv, "t,registered,keyframe,degenerate,inlier_ratio,fitness,iterations,min_information,"
                               "d_rx,d_ry,d_rz,d_x,d_y,d_z,vx,vy,vz,bax,bay,baz,ms,warning\n");
    }
    colrio::io::Trajectory estimate;
    std::vector<MemorySample> memory;
    std::vector<double> frame_ms, deskew_ms, preprocess_ms, register_ms, smoother_ms, map_ms, iterations, scan_points, map_points;
    std::size_t keyframes = 0, registered = 0, degenerate = 0, warnings = 0;
    std::string first_warning;
    const double start = reader.metadata().start_time;
    double next_progress = start + 30.0;
    const auto t0 = colrio::bench::Clock::now();
    colrio::io::RobotEventStream::Event event;
    while (events.next(event)) {
      if (duration > 0.0 && event.time > start + duration) break;
      frames.clear();
      if (event.kind == colrio::io::RobotEventStream::Kind::Imu) odometry.add_imu(events.imu(), frames);
      else if (event.kind == colrio::io::RobotEventStream::Kind::Lidar) odometry.add_lidar(events.lidar(), frames);
      for (const auto& f : frames) {
        frame_ms.push_back(f.process_ms);
        deskew_ms.push_back(f.deskew_ms);
        preprocess_ms.push_back(f.preprocess_ms);
        register_ms.push_back(f.register_ms);
        iterations.push_back(f.iterations);
        scan_points.push_back(static_cast<double>(f.scan_points));
        map_points.push_back(static_cast<double>(f.map_points));
        estimate.stamps.push_back(f.t);
        estimate.poses.push_back(f.world_T_body);
        keyframes += f.keyframe;
        if (f.keyframe) {
          smoother_ms.push_back(f.smoother_ms);
          map_ms.push_back(f.map_ms);
          if (keyframes % 100 == 0) memory.push_back({keyframes, heap_bytes(), rss_bytes()});
        }
        registered += f.registered;
        degenerate += f.degenerate_directions > 0;
        if (!f.warning.empty() && warnings++ == 0) first_warning = f.warning;
        if (frames_csv) {
          std::fprintf(frames_csv, "%.3f,%d,%d,%d,%.4f,%.5f,%d,%.4g", f.t, f.registered, f.keyframe,
                       f.degenerate_directions, f.inlier_ratio, f.fitness, f.iterations, f.min_information);
          for (int k = 0; k < 6; ++k) std::fprintf(frames_csv, ",%.5f", f.correction[k]);
          for (int k = 0; k < 3; ++k) std::fprintf(frames_csv, ",%.4f", f.velocity[k]);
          for (int k = 0; k < 3; ++k) std::fprintf(frames_csv, ",%.5f", f.accel_bias[k]);
          std::fprintf(frames_csv, ",%.2f,\"%s\"\n", f.process_ms, f.warning.c_str());
        }
      }
      if (event.time >= next_progress) {
        std::fprintf(stderr, "odometry: %.0f s of data, %zu sweeps, %zu keyframes, %.1f s elapsed\n",
                     event.time - start, frame_ms.size(), keyframes, colrio::bench::ms_since(t0) / 1e3);
        next_progress += 30.0;
      }
    }
    const double wall_s = colrio::bench::ms_since(t0) / 1e3;
    if (frames_csv) std::fclose(frames_csv);
    if (estimate.empty()) throw std::runtime_error("the odometry produced no pose (is the robot ever at rest?)");
    if (!trajectory_out.empty()) colrio::io::write_tum(trajectory_out, estimate);

    colrio::eval::EvaluationOptions options;
    const colrio::eval::Evaluation ev = colrio::eval::evaluate({{robot.name, reader.ground_truth(robot_id), estimate}}, options);
    const auto& r = ev.robots.front();
    const auto& c = odometry.counters();
    nlohmann::json out{{"robot", robot_id},
                       {"intensity", !no_intensity},
                       {"voxel_m", config.scan_voxel},
                       {"threads", config.gicp.num_threads},
                       {"frames", frame_ms.size()},
                       {"frame_ms_median", median(frame_ms)},
                       {"frame_ms_p95", quantile(frame_ms, 0.95)},
                       {"keyframes", keyframes},
                       {"gicp_iterations_median", median(iterations)},
                       {"scan_points_median", median(scan_points)},
                       {"map_points_median", median(map_points)},
                       {"deskew_ms_median", median(deskew_ms)},
                       {"preprocess_ms_median", median(preprocess_ms)},
                       {"register_ms_median", median(register_ms)},
                       {"keyframe_smoother_ms_median", median(smoother_ms)},
                       {"keyframe_map_ms_median", median(map_ms)},
                       {"registered_fraction", static_cast<double>(registered) / frame_ms.size()},
                       {"degenerate_frames", degenerate},
                       {"ate_rmse_m", r.ape.rmse},
                       {"ate_max_m", r.ape.max},
                       {"drift_percent", r.drift.translation_percent},
                       {"drift_segments", r.drift.segments},
                       {"wall_s", wall_s},
                       {"memory", memory_json(memory)},
                       {"warnings", warnings},
                       {"first_warning", first_warning},
                       {"counters",
                        {{"imu_non_finite", c.imu_non_finite},
                         {"imu_out_of_order", c.imu_out_of_order},
                         {"sweeps_before_alignment", c.sweeps_before_alignment},
                         {"sweeps_empty", c.sweeps_empty},
                         {"sweeps_imu_gap", c.sweeps_imu_gap},
                         {"registrations_failed", c.registrations_failed}}}};
    return out;
  });
}

}  // namespace

COLRIO_BENCH_COMMAND("odometry", "LiDAR-inertial odometry of one robot: frame time, ATE, drift", run_odometry);
