// Deskew: exact on a synthetic sweep with constant turn rate and velocity (weights and signs),
// and on a simulated VLP-16 sweep the deskewed cloud fits the world better than the raw one.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "../imu/sim_motion.hpp"
#include "colrio/geometry/so3.hpp"
#include "colrio/odometry/deskew.hpp"
#include "colrio/sim/imu.hpp"
#include "colrio/sim/scenario.hpp"
#include "colrio/sim/simulator.hpp"

using namespace colrio;

namespace {

constexpr double kGravity = 9.80;

imu::PreintegrationConfig config() {
  imu::PreintegrationConfig c;
  c.gravity = kGravity;
  return c;
}

// Level body turning at a constant rate while moving at a constant world velocity.
struct ConstantTwist {
  double yaw_rate = 0.8;
  Eigen::Vector3d velocity{1.5, 0.4, 0.0};
  Eigen::Isometry3d pose(double t) const {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(0.3 + yaw_rate * t, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    T.translation() = Eigen::Vector3d(2.0, -1.0, 0.5) + velocity * t;
    return T;
  }
  imu::ImuState state(double t) const {
    imu::ImuState s;
    s.t = t;
    s.R = pose(t).linear();
    s.p = pose(t).translation();
    s.v = velocity;
    return s;
  }
  // Samples offset from the sweep start so that the track has to interpolate at both ends.
  std::vector<io::ImuSample> samples(double t0, double t1, const Eigen::Vector3d& bias_g) const {
    std::vector<io::ImuSample> out;
    for (double t = t0 - 0.0037; t < t1 + 0.01; t += 0.005) {
      io::ImuSample s;
      s.t = t;
      s.gyro = Eigen::Vector3d(0, 0, yaw_rate) + bias_g;
      s.accel = Eigen::Vector3d(0, 0, kGravity);
      out.push_back(s);
    }
    return out;
  }
};

Eigen::Isometry3d body_T_lidar() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitY()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.1, 0.0, 0.35);
  return T;
}

}  // namespace

TEST(Deskew, ExactForConstantTurnRateAndVelocity) {
  const ConstantTwist motion;
  const Eigen::Vector3d bias_g(0.01, -0.02, 0.03);  // corrected with the state's bias
  io::LidarFrame frame;
  frame.stamp = 10.0;
  frame.duration = 0.1;
  std::vector<Eigen::Vector3d> world_points;
  for (int i = 0; i < 200; ++i) {
    const double dt = frame.duration * i / 199.0;
    const double a = 2 * M_PI * i / 200.0;
    const Eigen::Vector3d xw = motion.pose(frame.stamp).translation() +
                               Eigen::Vector3d(15 * std::cos(a), 15 * std::sin(a), 0.5 * std::sin(3 * a));
    world_points.push_back(xw);
    const Eigen::Isometry3d world_T_lidar = motion.pose(frame.stamp + dt) * body_T_lidar();
    frame.cloud.xyz.push_back((world_T_lidar.inverse() * xw).cast<float>());
    frame.cloud.time.push_back(static_cast<float>(dt));
    frame.cloud.intensity.push_back(static_cast<float>(i));
    frame.cloud.ring.push_back(static_cast<std::uint16_t>(i % 16));
  }
  imu::ImuState start = motion.state(frame.stamp);
  start.bias_g = bias_g;
  const odometry::ImuPoseTrack track(start, motion.samples(frame.stamp, frame.end_time(), bias_g),
                                     frame.end_time(), config());
  EXPECT_LT((track.pose(frame.end_time()).translation() - motion.pose(frame.end_time()).translation()).norm(), 1e-9);

  geometry::PointCloud out;
  const auto stats = odometry::deskew(frame, track, body_T_lidar(), {}, out);
  ASSERT_EQ(stats.kept, 200u);
  ASSERT_EQ(out.intensity.size(), 200u);
  EXPECT_FALSE(out.has_time());
  const Eigen::Isometry3d end_T_world = (motion.pose(frame.end_time()) * body_T_lidar()).inverse();
  double worst = 0.0, worst_raw = 0.0;
  for (std::size_t i = 0; i < out.size(); ++i) {
    const Eigen::Vector3d expected = end_T_world * world_points[i];
    worst = std::max(worst, (out.xyz[i].cast<double>() - expected).norm());
    worst_raw = std::max(worst_raw, (frame.cloud.xyz[i].cast<double>() - expected).norm());
    EXPECT_EQ(out.intensity[i], frame.cloud.intensity[i]);
  }
  EXPECT_LT(worst, 2e-5);    // float storage of 15 m points
  EXPECT_GT(worst_raw, 1.0);  // 0.08 rad of turn at 15 m: the raw sweep is badly distorted
}

TEST(Deskew, DropsOutOfRangeNonFiniteAndOutsideTheSweep) {
  const ConstantTwist motion;
  io::LidarFrame frame;
  frame.stamp = 3.0;
  frame.duration = 0.1;
  auto add = [&](Eigen::Vector3f x, float t) {
    frame.cloud.xyz.push_back(x);
    frame.cloud.time.push_back(t);
  };
  add({5, 0, 0}, 0.01f);                                              // kept
  add({0.2f, 0.1f, 0}, 0.02f);                                        // closer than min_range
  add({150, 0, 0}, 0.03f);                                            // beyond max_range
  add({std::numeric_limits<float>::quiet_NaN(), 0, 0}, 0.04f);        // NaN position
  add({5, 1, 0}, std::numeric_limits<float>::quiet_NaN());            // NaN time
  add({5, 2, 0}, 0.2f);                                               // after the sweep
  add({5, 3, 0}, -0.05f);                                             // before the sweep
  const odometry::ImuPoseTrack track(motion.state(frame.stamp), motion.samples(frame.stamp, frame.end_time(), {0, 0, 0}),
                                     frame.end_time(), config());
  geometry::PointCloud out;
  const auto stats = odometry::deskew(frame, track, body_T_lidar(), {}, out);
  EXPECT_EQ(stats.input, 7u);
  EXPECT_EQ(stats.kept, 1u);
  EXPECT_EQ(stats.out_of_range, 2u);
  EXPECT_EQ(stats.non_finite, 2u);
  EXPECT_EQ(stats.outside_sweep, 2u);

  io::LidarFrame empty = frame;
  empty.cloud.clear();  // an empty scan is no error: nothing to deskew
  EXPECT_EQ(odometry::deskew(empty, track, body_T_lidar(), {}, out).kept, 0u);
  EXPECT_TRUE(out.empty());
  io::LidarFrame ragged = frame;
  ragged.cloud.time.pop_back();
  EXPECT_THROW(odometry::deskew(ragged, track, body_T_lidar(), {}, out), std::invalid_argument);
  io::LidarFrame no_time = frame;
  no_time.cloud.time.clear();
  EXPECT_THROW(odometry::deskew(no_time, track, body_T_lidar(), {}, out), std::invalid_argument);
  io::LidarFrame longer = frame;
  longer.duration = 0.5;  // the track ends at 3.1 s
  EXPECT_THROW(odometry::deskew(longer, track, body_T_lidar(), {}, out), std::invalid_argument);
}

TEST(ImuPoseTrack, RejectsMissingCoverageAndGaps) {
  const ConstantTwist motion;
  auto samples = motion.samples(1.0, 1.1, {0, 0, 0});
  EXPECT_THROW(odometry::ImuPoseTrack(motion.state(0.9), samples, 1.1, config()), imu::ImuError);  // starts too early
  EXPECT_THROW(odometry::ImuPoseTrack(motion.state(1.0), samples, 1.5, config()), imu::ImuError);  // ends too late
  EXPECT_THROW(odometry::ImuPoseTrack(motion.state(1.0), samples, 0.9, config()), std::invalid_argument);
  auto gap = samples;
  gap.erase(gap.begin() + 5, gap.begin() + 17);  // 65 ms without data
  EXPECT_THROW(odometry::ImuPoseTrack(motion.state(1.0), gap, 1.1, config()), imu::ImuGapError);
  auto noisy = samples;
  noisy[6].accel.x() = std::numeric_limits<double>::quiet_NaN();
  noisy[9].t = noisy[8].t;  // repeated stamp
  const odometry::ImuPoseTrack track(motion.state(1.0), noisy, 1.1, config());
  EXPECT_EQ(track.skipped(), 2);
  EXPECT_LT((track.pose(1.1).translation() - motion.pose(1.1).translation()).norm(), 1e-9);
}

namespace {

// Point-to-plane distances of a cloud in the LiDAR frame at the sweep end to the simulated world's
// solid objects (the ground is left out: motion along a flat ground hardly shows), along the ray
// from the true sensor position at the sweep end.
struct WorldFit {
  double median = 0.0, p90 = 0.0;
};

WorldFit fit_to_world(const sim::World& world, const Eigen::Isometry3d& world_T_lidar,
                      const geometry::PointCloud& cloud) {
  std::vector<double> d;
  const Eigen::Vector3d o = world_T_lidar.translation();
  for (const auto& x : cloud.xyz) {
    const Eigen::Vector3d xw = world_T_lidar * x.cast<double>();
    const double r = (xw - o).norm();
    const Eigen::Vector3d dir = (xw - o) / r;
    const auto hit = world.cast(o, dir, 2.0 * r + 5.0);
    if (hit && hit->primitive >= 0) d.push_back(std::fabs((r - hit->t) * hit->normal.dot(dir)));
  }
  std::sort(d.begin(), d.end());
  EXPECT_GT(d.size(), 2000u) << "enough points on objects";
  return {d[d.size() / 2], d[d.size() * 9 / 10]};
}

}  // namespace

TEST(Deskew, SimulatedSweepFitsTheWorldBetterThanRaw) {
  const sim::Simulation simulation(sim::load_scenario(COLRIO_SOURCE_DIR "/deploy/scenarios/ugv3_campus.yaml"));
  const std::size_t robot = 0;
  const sim::Trajectory& trajectory = simulation.trajectory(robot);
  const sim::RobotSpec& spec = simulation.scenario().robots[robot];
  const double period = simulation.lidar(robot).period();
  // The sweep of the first 60 s with the fastest turn: the hardest case for deskew.
  std::uint64_t best = 0;
  double best_rate = -1.0;
  for (std::uint64_t k = 30; k < 600; ++k) {
    const double rate = std::fabs(trajectory.state((k + 0.5) * period).angular_velocity.z());
    if (rate > best_rate) best_rate = rate, best = k;
  }
  ASSERT_GT(best_rate, 0.1) << "the slice has a turn";
  io::LidarFrame frame;
  simulation.render_frame(robot, best, simulation.scenario().seed, frame);
  ASSERT_GT(frame.cloud.size(), 10000u);

  // Noisy, biased IMU of the scenario's model, 200 Hz from 0.1 s before the sweep.
  sim::ImuSimulator imu(spec.imu, simulation.scenario().gravity, sim::Rng(5));
  std::vector<io::ImuSample> samples;
  imu::ImuState start = test::true_state(trajectory, frame.stamp);
  for (double t = frame.stamp - 0.1; t < frame.end_time() + 0.02; t += 1.0 / spec.imu.rate_hz) {
    if (t <= frame.stamp) {
      start.bias_g = imu.gyro_bias();
      start.bias_a = imu.accel_bias();
    }
    samples.push_back(imu.measure(trajectory.state(t)));
  }
  imu::PreintegrationConfig cfg = config();
  cfg.noise = imu::ImuNoise::from_info(spec.imu);
  const odometry::ImuPoseTrack track(start, samples, frame.end_time(), cfg);

  odometry::DeskewConfig dc;
  dc.min_range = spec.lidar.info.min_range;
  dc.max_range = spec.lidar.info.max_range;
  geometry::PointCloud deskewed;
  const auto stats = odometry::deskew(frame, track, spec.body_T_lidar, dc, deskewed);
  EXPECT_EQ(stats.kept, frame.cloud.size());  // the simulator already keeps to the range limits

  const Eigen::Isometry3d world_T_lidar =
      geometry::make_pose(trajectory.state(frame.end_time()).orientation, trajectory.state(frame.end_time()).position) *
      spec.body_T_lidar;
  const WorldFit raw = fit_to_world(simulation.world(), world_T_lidar, frame.cloud);
  const WorldFit fixed = fit_to_world(simulation.world(), world_T_lidar, deskewed);
  std::printf("world fit on objects: raw median %.4f p90 %.4f m, deskewed median %.4f p90 %.4f m\n", raw.median,
              raw.p90, fixed.median, fixed.p90);
  EXPECT_LT(fixed.median, 0.5 * raw.median);
  EXPECT_LT(fixed.p90, 0.5 * raw.p90);
  // The deskewed sweep is at the level of the range noise (median |N(0, 3 cm)| is 2 cm).
  EXPECT_LT(fixed.median, 0.6745 * spec.lidar.info.range_noise);
  RecordProperty("raw_median_m", std::to_string(raw.median));
  RecordProperty("deskewed_median_m", std::to_string(fixed.median));
}
