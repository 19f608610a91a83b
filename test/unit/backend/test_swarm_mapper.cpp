// SwarmMapper input handling without clouds: odometry chains, what is kept aside (keyframes
// without a descriptor, ranges to robots that never appear), what is refused, and the gates that
// drop ranges before they reach the graph, and the noise calibration of each robot's odometry.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include "colrio/backend/marginal_covariance.hpp"
#include "colrio/backend/swarm_mapper.hpp"

using namespace colrio;

namespace {

backend::MapperKeyframe keyframe(std::uint16_t robot, std::uint32_t index, double x) {
  backend::MapperKeyframe k;
  k.robot = robot;
  k.session = 1;
  k.index = index;
  k.stamp = index;
  k.odom_T_body.translation() = Eigen::Vector3d(x, 0.0, 0.0);
  return k;
}

backend::MapperRange range(std::uint16_t robot, std::uint16_t peer, double stamp, double distance,
                           std::optional<io::UwbSignal> signal) {
  backend::MapperRange r;
  r.robot = robot;
  r.session = 1;
  r.peer = peer;
  r.stamp = stamp;
  r.distance = distance;
  r.signal = signal;
  return r;
}

}  // namespace

TEST(SwarmMapper, OdometryChainIsKeptAndTheFirstRobotDefinesTheWorld) {
  backend::SwarmMapper mapper;
  for (std::uint32_t i = 0; i < 5; ++i) mapper.add_keyframe(keyframe(0, i, 1.0 * i));
  const auto u = mapper.update();
  EXPECT_TRUE(u.solved);
  const auto e = mapper.estimates();
  ASSERT_EQ(e.size(), 1u);
  EXPECT_TRUE(e[0].aligned);
  ASSERT_EQ(e[0].world_T_body.size(), 5u);
  for (std::uint32_t i = 0; i < 5; ++i) EXPECT_NEAR(e[0].world_T_body[i].translation().x(), 1.0 * i, 1e-9);
  EXPECT_EQ(mapper.counters().keyframes, 5u);
  // No cloud was sent: every keyframe waits for one before place recognition (its descriptor may
  // come with it), and none is lost.
  EXPECT_EQ(mapper.counters().keyframes_awaiting_cloud, 5u);
  EXPECT_EQ(mapper.counters().keyframes_without_descriptor, 0u);
}

// The frame a correction goes back to the robot in: fitted over every keyframe, so that the
// estimates' own errors average out and a drift correction shows as what it is.
TEST(FitFrame, RecoversTheTransformBetweenPairedPosesAndAveragesTheirErrors) {
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(0.8, Eigen::Vector3d(0.1, -0.2, 1.0).normalized()).toRotationMatrix();
  X.translation() = Eigen::Vector3d(5.0, -3.0, 1.0);
  std::vector<Eigen::Isometry3d> a, b;
  for (int i = 0; i < 200; ++i) {
    Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
    p.linear() = Eigen::AngleAxisd(0.05 * i, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    p.translation() = Eigen::Vector3d(0.5 * i, 0.1 * i, 0.0);  // nearly a line: the rotations hold the fit
    Eigen::Isometry3d noise = Eigen::Isometry3d::Identity();
    noise.linear() = Eigen::AngleAxisd(0.01 * n(rng), Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized()).toRotationMatrix();
    noise.translation() = 0.05 * Eigen::Vector3d(n(rng), n(rng), n(rng));
    a.push_back(p);
    b.push_back(noise * X * p);
  }
  const Eigen::Isometry3d fit = backend::fit_frame(a, b);
  // 200 poses with 5 cm and 10 mrad of noise each: the fit is within a few sigma / sqrt(200).
  EXPECT_LT((fit.translation() - X.translation()).norm(), 0.05);
  EXPECT_LT(Eigen::AngleAxisd(fit.linear() * X.linear().transpose()).angle(), 0.004);
  EXPECT_THROW(backend::fit_frame(a, {}), std::invalid_argument);
  EXPECT_THROW(backend::fit_frame({}, {}), std::invalid_argument);
}

TEST(SwarmMapper, ASecondRobotStaysInItsOwnFrameUntilSomethingAlignsIt) {
  backend::SwarmMapper mapper;
  for (std::uint32_t i = 0; i < 3; ++i) mapper.add_keyframe(keyframe(0, i, i));
  for (std::uint32_t i = 0; i < 3; ++i) mapper.add_keyframe(keyframe(1, i, 10.0 + i));
  mapper.update();
  const auto e = mapper.estimates();
  ASSERT_EQ(e.size(), 2u);
  EXPECT_TRUE(e[0].aligned);
  EXPECT_FALSE(e[1].aligned);
  EXPECT_NEAR(e[1].world_T_body[2].translation().x(), 12.0, 1e-9);  // its odometry, untouched
  EXPECT_LT((e[1].world_T_odom.matrix() - Eigen::Matrix4d::Identity()).norm(), 1e-9);  // and its own frame
}

TEST(SwarmMapper, RangesToUnknownRobotsWaitAndBadRangesAreCounted) {
  backend::SwarmMapper mapper;
  for (std::uint32_t i = 0; i < 3; ++i) mapper.add_keyframe(keyframe(0, i, i));
  const io::UwbSignal los{-83.0f, -80.0f}, blocked{-96.0f, -80.0f};  // gaps of 3 and 16 dB
  mapper.add_range(range(0, 7, 1.0, 5.0, los));           // robot 7 never sent a keyframe
  mapper.add_range(range(0, 7, 1.1, 5.0, std::nullopt));  // a radio without signal fields: not gated by them
  mapper.add_range(range(0, 7, 1.5, 5.0, blocked));       // likely NLOS
  mapper.add_range(range(0, 7, 1.6, 0.2, los));           // below the minimum range
  mapper.add_range(range(0, 7, 1.7, std::numeric_limits<double>::quiet_NaN(), los));
  // Robot 7 measures nothing: the consistency test's window of t = 1-2 s waits for it 5 s, then
  // hands on its two ranges untested (too few).
  mapper.add_range(range(0, 7, 7.05, 5.0, los));
  EXPECT_NO_THROW(mapper.update());
  const auto& c = mapper.counters();
  EXPECT_EQ(c.ranges_received, 6u);
  EXPECT_EQ(c.ranges_untested, 2u);
  EXPECT_EQ(c.ranges_likely_nlos, 1u);
  EXPECT_EQ(c.ranges_too_short, 1u);
  EXPECT_EQ(c.ranges_invalid, 1u);
  EXPECT_EQ(c.ranges_waiting, 2u);
  EXPECT_EQ(c.ranges_added, 0u);
}

TEST(SwarmMapper, RefusesNonFinitePosesAndIndicesThatDoNotIncrease) {
  backend::SwarmMapper mapper;
  mapper.add_keyframe(keyframe(0, 4, 0.0));
  EXPECT_THROW(mapper.add_keyframe(keyframe(0, 4, 1.0)), std::invalid_argument);
  EXPECT_THROW(mapper.add_keyframe(keyframe(0, 2, 1.0)), std::invalid_argument);
  auto bad = keyframe(0, 5, 0.0);
  bad.odom_T_body.translation().x() = std::numeric_limits<double>::infinity();
  EXPECT_THROW(mapper.add_keyframe(bad), std::invalid_argument);
  EXPECT_EQ(mapper.counters().keyframes, 1u);
  // A new session of the same robot is a new trajectory: its indices start again.
  auto next = keyframe(0, 0, 0.0);
  next.session = 2;
  EXPECT_NO_THROW(mapper.add_keyframe(next));
  EXPECT_EQ(mapper.estimates().size(), 2u);
}

// Two robots drive three laps of a circle, loops tie each keyframe of the later laps to its place
// on the first, and both state the same odometry noise; robot 1's true noise is four times robot
// 0's. Calibrated as one class, the better robot would stiffen the worse one's odometry; each is
// calibrated on its own, to what its own residuals support.
TEST(SwarmMapper, EachRobotsOdometryNoiseIsCalibratedOnItsOwn) {
  backend::SwarmMapperConfig config;
  config.ranges = false;
  config.calibrate_noise = true;
  backend::SwarmMapper mapper(config);
  constexpr int kPerLap = 40, kLaps = 3;
  constexpr double kRadius = 10.0, kStatedM = 0.01, kStatedRad = 0.0005;
  const double true_m[2] = {0.005, 0.02}, true_rad[2] = {0.00025, 0.001};
  std::mt19937 rng(7);
  std::normal_distribution<double> unit(0.0, 1.0);
  const auto on_circle = [&](int k) {
    const double a = 2.0 * M_PI * k / kPerLap;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(a + M_PI / 2.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    T.translation() = Eigen::Vector3d(kRadius * std::cos(a), kRadius * std::sin(a), 0.0);
    return T;
  };
  for (std::uint16_t robot : {0, 1}) {
    Eigen::Isometry3d odom = on_circle(0);
    for (int k = 0; k < kPerLap * kLaps; ++k) {
      if (k > 0) {
        const Eigen::Isometry3d step = on_circle(k - 1).inverse() * on_circle(k);
        Eigen::Isometry3d noise = Eigen::Isometry3d::Identity();
        noise.linear() = Eigen::AngleAxisd(true_rad[robot] * unit(rng), Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                         Eigen::AngleAxisd(true_rad[robot] * unit(rng), Eigen::Vector3d::UnitY()).toRotationMatrix() *
                         Eigen::AngleAxisd(true_rad[robot] * unit(rng), Eigen::Vector3d::UnitX()).toRotationMatrix();
        noise.translation() = true_m[robot] * Eigen::Vector3d(unit(rng), unit(rng), unit(rng));
        odom = odom * step * noise;
      }
      backend::MapperKeyframe kf;
      kf.robot = robot;
      kf.session = 1;
      kf.index = static_cast<std::uint32_t>(k);
      kf.stamp = k;
      kf.odom_T_body = odom;
      kf.relative_covariance.diagonal() << Eigen::Vector3d::Constant(kStatedRad * kStatedRad),
          Eigen::Vector3d::Constant(kStatedM * kStatedM);
      mapper.add_keyframe(kf);
    }
    for (int k = kPerLap; k < kPerLap * kLaps; ++k) {  // exact loops to the first lap
      backend::MapperLoop loop;
      loop.robot_a = loop.robot_b = robot;
      loop.session_a = loop.session_b = 1;
      loop.index_a = static_cast<std::uint32_t>(k % kPerLap);
      loop.index_b = static_cast<std::uint32_t>(k);
      loop.covariance = backend::Matrix6d::Identity() * 1e-6;
      mapper.add_loop(loop);
    }
  }
  mapper.finish();
  const auto& c = mapper.counters();
  EXPECT_EQ(c.intra_accepted, 2u * kPerLap * (kLaps - 1));
  ASSERT_EQ(c.odometry_information_scale.count(0), 1u);
  ASSERT_EQ(c.odometry_information_scale.count(1), 1u);
  // Information scales to the stated noise: (0.01 / 0.005)^2 = 4 for robot 0, (0.01 / 0.02)^2 =
  // 0.25 for robot 1 (rotation alike), so 16 between them.
  const double s0 = c.odometry_information_scale.at(0), s1 = c.odometry_information_scale.at(1);
  std::printf("odometry information scales: robot 0 %.3f, robot 1 %.3f\n", s0, s1);
  EXPECT_GT(s0, 2.0);
  EXPECT_LT(s0, 8.0);
  EXPECT_GT(s1, 0.125);
  EXPECT_LT(s1, 0.5);
}

// The covariance a correction carries: on an odometry chain the newest keyframe's is exactly its
// marginal in the graph, though the whole-graph solve that gave it was merged updates after its
// snapshot (SwarmMapperConfig::whole_graph_merge_after_updates), so the keyframes since were
// carried along the odometry; a robot not in the world has none.
TEST(SwarmMapper, NewestCovarianceOfAChainIsItsMarginalAndGrowsWithTheOdometry) {
  backend::SwarmMapper mapper;
  double last_trace = 0.0;
  std::size_t seen = 0;
  for (std::uint32_t i = 0; i < 40; ++i) {
    backend::MapperKeyframe k = keyframe(0, i, 1.0 * i);
    k.odom_T_body.linear() = Eigen::AngleAxisd(0.05 * i, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    k.relative_covariance.diagonal() << 1e-6, 2e-6, 1e-5, 4e-4, 1e-4, 2e-4;
    mapper.add_keyframe(k);
    mapper.add_keyframe(keyframe(1, i, 0.5 * i));
    if (i % 3 != 2) continue;
    mapper.update();
    const auto estimates = mapper.estimates();
    ASSERT_EQ(estimates.size(), 2u);
    EXPECT_FALSE(estimates[1].newest_covariance) << "robot 1 is not in the world frame";
    if (!estimates[0].newest_covariance) continue;
    ++seen;
    const backend::Key newest = backend::make_key(0, estimates[0].indices.back());
    const backend::Matrix6d marginal = backend::marginal_covariances(mapper.graph(), {newest}).at(newest);
    const backend::Matrix6d& covariance = *estimates[0].newest_covariance;
    EXPECT_LT((covariance - marginal).norm(), 1e-9 * marginal.norm()) << "keyframe " << i << "\n" << covariance << "\n\n" << marginal;
    EXPECT_GT(covariance.trace(), last_trace) << "keyframe " << i;
    last_trace = covariance.trace();
  }
  EXPECT_GE(seen, 10u);
  EXPECT_EQ(mapper.counters().marginals_failed, 0u);
}
