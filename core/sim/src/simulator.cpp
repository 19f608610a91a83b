#include "colrio/sim/simulator.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <memory>
#include <mutex>
#include <thread>

#include "colrio/geometry/so3.hpp"
#include "colrio/io/trajectory.hpp"
#include "colrio/sim/imu.hpp"
#include "colrio/sim/random.hpp"

namespace colrio::sim {
namespace {
constexpr std::uint64_t kImuStream = 0x494D5531;    // "IMU1"
constexpr std::uint64_t kLidarStream = 0x4C494431;  // "LID1"

// Count of samples k >= 0 with k / rate <= duration (a small tolerance keeps exact multiples in).
std::uint64_t samples_within(double duration, double rate) {
  return static_cast<std::uint64_t>(std::floor(duration * rate + 1e-9)) + 1;
}
}  // namespace

Simulation::Simulation(Scenario scenario)
    : scenario_(std::move(scenario)),
      world_(Terrain(scenario_.terrain), scenario_.primitives),
      movers_(&world_.terrain(), scenario_.movers) {
  trajectories_.reserve(scenario_.robots.size());
  for (const auto& r : scenario_.robots) {
    trajectories_.emplace_back(r.trajectory, &world_.terrain());
    lidars_.emplace_back(r.lidar, r.body_T_lidar);
  }
}

double Simulation::default_duration() const {
  if (scenario_.duration > 0.0) return scenario_.duration;
  double end = 0.0;
  for (const auto& t : trajectories_) end = std::max(end, t.end_time());
  return end;
}

void Simulation::render_frame(std::size_t robot, std::uint64_t k, std::uint64_t seed, io::LidarFrame& frame) const {
  Rng rng(seed, kLidarStream, scenario_.robots[robot].id, k);
  const auto& lidar = lidars_[robot];
  const double stamp = static_cast<double>(k) * lidar.period();
  lidar.render(world_, trajectories_[robot], stamp + scenario_.realism.lidar_time_offset, rng, frame,
               movers_.empty() ? nullptr : &movers_);
  frame.stamp = stamp;
}

UwbSimulator Simulation::uwb(std::uint64_t seed) const {
  std::vector<UwbRadio> radios;
  for (std::size_t i = 0; i < trajectories_.size(); ++i)
    radios.push_back({scenario_.robots[i].id, &trajectories_[i], scenario_.robots[i].antenna});
  return UwbSimulator(scenario_.uwb, world_, std::move(radios), seed, movers_.empty() ? nullptr : &movers_);
}

io::DatasetMetadata Simulation::metadata(std::uint64_t seed, double duration) const {
  io::DatasetMetadata m;
  m.name = scenario_.name;
  m.seed = seed;
  m.gravity = scenario_.gravity;
  m.start_time = 0.0;
  m.end_time = duration;
  for (const auto& r : scenario_.robots) {
    io::RobotInfo info;
    info.id = r.id;
    info.name = r.name;
    info.kind = r.trajectory.kind == VehicleKind::Ground ? "ground" : "aerial";
    info.body_T_lidar = r.stated_body_T_lidar;
    info.antenna = r.antenna;
    info.lidar = r.lidar.info;
    info.imu = r.imu;
    info.uwb = scenario_.uwb.info;
    m.robots.push_back(io::with_default_files(info));
  }
  return m;
}

DatasetSummary Simulation::write_dataset(const std::filesystem::path& dir, const SimulationOptions& options) const {
  const std::uint64_t seed = options.seed.value_or(scenario_.seed);
  const double duration = options.duration.value_or(default_duration());
  if (!(duration > 0.0) || !std::isfinite(duration)) throw std::invalid_argument("duration must be positive");
  const io::DatasetMetadata meta = metadata(seed, duration);
  std::filesystem::create_directories(dir / "ground_truth");
  for (const auto& r : meta.robots) std::filesystem::create_directories((dir / r.imu_file).parent_path());

  DatasetSummary summary;
  summary.duration = duration;
  const std::size_t n = trajectories_.size();

  // LiDAR jobs, robot-major, so each robot's file is written front to back.
  struct Job {
    std::size_t robot;
    std::uint64_t frame;
  };
  std::vector<Job> jobs;
  for (std::size_t i = 0; i < n; ++i) {
    const double period = lidars_[i].period();
    const auto frames = static_cast<std::uint64_t>(std::floor(duration / period + 1e-9));  // complete sweeps only
    for (std::uint64_t k = 0; k < frames; ++k) jobs.push_back({i, k});
  }
  const int threads = std::max(1, options.threads);
  const std::size_t slots = 4 * static_cast<std::size_t>(threads);
  std::vector<std::vector<std::uint8_t>> bytes(slots);
  std::vector<std::uint64_t> points(slots);
  std::vector<long long> ready(slots, -1);  // job index held by each slot, -1 = empty
  std::mutex mutex;
  std::condition_variable cv;
  std::atomic<std::size_t> next_job{0};
  std::size_t written = 0;
  bool abort = false;
  std::exception_ptr error;

  auto worker = [&] {
    io::LidarFrame frame;
    std::vector<std::uint8_t> encoded;
    for (;;) {
      const std::size_t j = next_job++;
      if (j >= jobs.size()) return;
      {
        std::unique_lock<std::mutex> lock(mutex);
        cv.wait(lock, [&] { return abort || j < written + slots; });
        if (abort) return;
      }
      try {
        render_frame(jobs[j].robot, jobs[j].frame, seed, frame);
        io::LidarWriter::encode(frame, io::LidarEncoding{}, lidars_[jobs[j].robot].config().info.rings, encoded);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!error) error = std::current_exception();
        abort = true;
        cv.notify_all();
        return;
      }
      std::lock_guard<std::mutex> lock(mutex);
      std::swap(bytes[j % slots], encoded);
      points[j % slots] = frame.cloud.size();
      ready[j % slots] = static_cast<long long>(j);
      cv.notify_all();
    }
  };
  std::vector<std::thread> pool;
  for (int k = 0; k < threads; ++k) pool.emplace_back(worker);
  auto stop_pool = [&] {
    {
      std::lock_guard<std::mutex> lock(mutex);
      abort = true;
    }
    cv.notify_all();
    for (auto& t : pool)
      if (t.joinable()) t.join();
  };

  try {
    // IMU and ground truth (cheap) while the pool starts on the LiDAR frames.
    for (std::size_t i = 0; i < n; ++i) {
      const auto& r = scenario_.robots[i];
      io::ImuWriter imu(dir / meta.robots[i].imu_file, r.id, r.imu.rate_hz);
      io::Trajectory truth;  // world_T_body at every IMU stamp
      ImuSimulator model(r.imu, scenario_.gravity, Rng(seed, kImuStream, r.id), r.imu_axis_errors);
      const std::uint64_t count = samples_within(duration, r.imu.rate_hz);
      truth.stamps.reserve(count);
      truth.poses.reserve(count);
      double length = 0.0;
      Eigen::Vector3d previous = trajectories_[i].state(0.0).position;
      for (std::uint64_t k = 0; k < count; ++k) {
        const MotionState s = trajectories_[i].state(static_cast<double>(k) / r.imu.rate_hz);
        imu.write(model.measure(s));
        truth.stamps.push_back(s.t);
        truth.poses.push_back(geometry::make_pose(s.orientation, s.position));
        length += (s.position - previous).norm();
        previous = s.position;
      }
      imu.close();
      io::write_tum((dir / meta.robots[i].ground_truth_file).string(), truth);
      summary.imu_samples += count;
      summary.path_length.push_back(length);
    }

    // UWB: one pass over all pairs, each range appended to the measuring robot's file.
    {
      std::vector<std::unique_ptr<io::UwbWriter>> writers;
      for (std::size_t i = 0; i < n; ++i)
        writers.push_back(std::make_unique<io::UwbWriter>(dir / meta.robots[i].uwb_file, scenario_.robots[i].id));
      uwb(seed).run(0.0, duration + 1e-9, [&](const UwbMeasurement& m) {
        writers[m.measurer]->write(m.range);
        ++summary.uwb_ranges;
        if (!m.range.true_los) ++summary.nlos_ranges;
      });
      for (auto& w : writers) w->close();
    }

    // LiDAR: take the rendered frames in job order.
    std::vector<std::unique_ptr<io::LidarWriter>> lidar_writers;
    for (std::size_t i = 0; i < n; ++i)
      lidar_writers.push_back(std::make_unique<io::LidarWriter>(
          dir / meta.robots[i].lidar_file, scenario_.robots[i].id, scenario_.robots[i].lidar.info.rings));
    std::vector<std::uint8_t> frame_bytes;
    const std::size_t report_every = std::max<std::size_t>(1, jobs.size() / 100);
    for (std::size_t j = 0; j < jobs.size(); ++j) {
      {
        std::unique_lock<std::mutex> lock(mutex);
        cv.wait(lock, [&] { return error || ready[j % slots] == static_cast<long long>(j); });
        if (error) std::rethrow_exception(error);
        std::swap(frame_bytes, bytes[j % slots]);
        summary.lidar_points += points[j % slots];
        ready[j % slots] = -1;
        written = j + 1;
      }
      cv.notify_all();
      lidar_writers[jobs[j].robot]->write_encoded(frame_bytes);
      ++summary.lidar_frames;
      if (options.progress && (j % report_every == 0 || j + 1 == jobs.size()))
        options.progress(static_cast<double>(j + 1) / static_cast<double>(jobs.size()));
    }
    for (auto& w : lidar_writers) w->close();
    stop_pool();
    io::write_metadata(dir, meta);
  } catch (...) {
    stop_pool();
    throw;
  }
  return summary;
}

}  // namespace colrio::sim
