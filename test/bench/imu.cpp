// colrio_bench imu: cost of IMU preintegration per sample, of deskewing a VLP-16-sized sweep, and
// of one fixed-lag smoother update (solve + marginalisation) per keyframe with a full window.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "../unit/odometry/synthetic_window.hpp"
#include "bench_command.hpp"
#include "colrio/odometry/deskew.hpp"
#include "colrio/odometry/fixed_lag_smoother.hpp"

namespace {

using namespace colrio::bench;  // Clock, ms_since, quantile, median


// Preintegration: ns per sample over `samples` samples of the simulated aerial path, median of runs.
double preintegration_ns(int samples, int repeat) {
  static const colrio::sim::Trajectory trajectory(colrio::test::aerial_path(), nullptr);
  const auto data = colrio::test::ideal_samples(trajectory, 1.0, 1.0 + samples / 200.0, 200.0, 9.80);
  std::vector<double> ns;
  colrio::imu::PreintegrationConfig config;
  config.max_gap = 1.0;
  for (int r = 0; r < repeat; ++r) {
    colrio::imu::ImuPreintegrator pre(config);
    const auto t0 = Clock::now();
    for (const auto& s : data) (void)pre.add(s);
    ns.push_back(ms_since(t0) * 1e6 / static_cast<double>(data.size()));
    if (!pre.delta_v().allFinite()) throw std::runtime_error("preintegration diverged");
  }
  return quantile(ns, 0.5);
}

// Deskew of a sweep of 16 x 1800 points at 10 Hz while turning at 0.5 rad/s and driving at 2 m/s.
double deskew_ms(int repeat, std::size_t& points) {
  const double g = 9.80, yaw_rate = 0.5;
  colrio::io::LidarFrame frame;
  frame.stamp = 5.0;
  frame.duration = 0.1;
  for (int c = 0; c < 1800; ++c) {
    for (int r = 0; r < 16; ++r) {
      const double az = -2 * M_PI * c / 1800.0, el = (-15.0 + 2.0 * r) * M_PI / 180.0, range = 5.0 + 30.0 * ((c * 7 + r) % 13) / 13.0;
      frame.cloud.xyz.emplace_back(static_cast<float>(range * std::cos(el) * std::cos(az)),
                                   static_cast<float>(range * std::cos(el) * std::sin(az)), static_cast<float>(range * std::sin(el)));
      frame.cloud.time.push_back(static_cast<float>(frame.duration * c / 1800.0 + r * 2.304e-6));
      frame.cloud.intensity.push_back(static_cast<float>(r));
      frame.cloud.ring.push_back(static_cast<std::uint16_t>(r));
    }
  }
  points = frame.cloud.size();
  std::vector<colrio::io::ImuSample> samples;
  for (double t = 4.99; t < 5.12; t += 0.005) {
    colrio::io::ImuSample s;
    s.t = t;
    s.gyro = Eigen::Vector3d(0, 0, yaw_rate);
    s.accel = Eigen::Vector3d(0, 2.0 * yaw_rate, g);
    samples.push_back(s);
  }
  colrio::imu::ImuState start;
  start.t = frame.stamp;
  start.v = Eigen::Vector3d(2.0, 0, 0);
  colrio::imu::PreintegrationConfig config;
  config.gravity = g;
  Eigen::Isometry3d body_T_lidar = Eigen::Isometry3d::Identity();
  body_T_lidar.translation() = Eigen::Vector3d(0.1, 0, 0.35);
  std::vector<double> ms;
  colrio::geometry::PointCloud out;
  for (int r = 0; r < repeat; ++r) {
    const auto t0 = Clock::now();
    const colrio::odometry::ImuPoseTrack track(start, samples, frame.end_time(), config);
    colrio::odometry::deskew(frame, track, body_T_lidar, {}, out);
    ms.push_back(ms_since(t0));
  }
  return quantile(ms, 0.5);
}

int run_imu(int argc, char** argv) {
  CLI::App app{"colrio_bench imu: median IMU preintegration cost per sample, deskew cost per sweep and fixed-lag "
               "smoother update cost per keyframe"};
  int samples = 20000, repeat = 20, keyframes = 60, window = 10;
  app.add_option("--samples", samples, "IMU samples per preintegration run")->check(CLI::Range(10, 10000000));
  app.add_option("--repeat", repeat, "runs of the preintegration and deskew timings")->check(CLI::Range(1, 10000));
  app.add_option("--keyframes", keyframes, "keyframes fed to the smoother")->check(CLI::Range(3, 100000));
  app.add_option("--window", window, "smoother window")->check(CLI::Range(2, 1000));
  CLI11_PARSE(app, argc, argv);
  return colrio::bench::run_and_print("imu", [&] {
    nlohmann::json out;
    out["preintegration_ns_per_sample_median"] = preintegration_ns(samples, repeat);
    std::size_t points = 0;
    out["deskew_ms_median"] = deskew_ms(repeat, points);
    out["deskew_points"] = points;

    colrio::test::SyntheticWindowOptions options;
    options.keyframes = keyframes;
    options.start = 1.2;
    const colrio::test::SyntheticWindow w = colrio::test::make_synthetic_window(options);
    colrio::odometry::FixedLagSmootherConfig config;
    config.window = static_cast<std::size_t>(window);
    colrio::odometry::FixedLagSmoother smoother(config);
    std::vector<double> update_ms;
    int iterations = 0;
    for (colrio::odometry::Key k = 0; k < w.truth.size(); ++k) {
      colrio::test::add_keyframe(smoother, w, k);
      const auto t0 = Clock::now();
      const auto summary = smoother.update();
      const double ms = ms_since(t0);
      if (!summary.usable) throw std::runtime_error("smoother: " + summary.message);
      if (k >= static_cast<colrio::odometry::Key>(window)) {  // window full: every update also marginalises
        update_ms.push_back(ms);
        iterations += summary.iterations;
      }
    }
    const auto& last = smoother.state(smoother.newest());
    out["smoother_window"] = window;
    out["smoother_updates_timed"] = update_ms.size();
    out["smoother_update_ms_median"] = quantile(update_ms, 0.5);
    out["smoother_update_ms_p95"] = quantile(update_ms, 0.95);
    out["smoother_iterations_mean"] = update_ms.empty() ? 0.0 : static_cast<double>(iterations) / update_ms.size();
    out["smoother_final_position_error_m"] = (last.p - w.truth.back().p).norm();
    return out;
  });
}

}  // namespace

COLRIO_BENCH_COMMAND("imu", "IMU preintegration, deskew and fixed-lag smoother timings", run_imu);
