// Preintegration: bias Jacobians against numerical differentiation, noise-free simulated IMU
// against the truth, bias correction, covariance against Monte Carlo, and bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "colrio/geometry/so3.hpp"
#include "colrio/imu/preintegration.hpp"
#include "colrio/sim/random.hpp"
#include "sim_motion.hpp"

using namespace colrio;
using imu::ImuPreintegrator;
using imu::ImuStatus;

namespace {

constexpr double kRate = 200.0, kGravity = 9.80;

imu::PreintegrationConfig config() {
  imu::PreintegrationConfig c;
  c.gravity = kGravity;
  return c;
}

ImuPreintegrator integrate(const std::vector<io::ImuSample>& samples, const Eigen::Vector3d& bg,
                           const Eigen::Vector3d& ba) {
  ImuPreintegrator pre(config(), bg, ba);
  for (const auto& s : samples) {
    const ImuStatus status = pre.add(s);
    EXPECT_TRUE(status == ImuStatus::Integrated || status == ImuStatus::Started) << imu::to_string(status);
  }
  return pre;
}

double rotation_error_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return geometry::so3_log(Eigen::Matrix3d(a.transpose() * b)).norm() * 180.0 / M_PI;
}

// Samples of the aerial path (turning and tilting: every Jacobian block is exercised).
std::vector<io::ImuSample> moving_samples(double t0, double seconds) {
  static const sim::Trajectory trajectory(test::aerial_path(), nullptr);
  return test::ideal_samples(trajectory, t0, t0 + seconds, kRate, kGravity);
}

}  // namespace

TEST(Preintegration, BiasJacobiansMatchNumericalDifferentiation) {
  const auto samples = moving_samples(3.0, 1.0);
  const Eigen::Vector3d bg(0.01, -0.02, 0.015), ba(0.05, 0.1, -0.08);
  const ImuPreintegrator pre = integrate(samples, bg, ba);
  const double h = 1e-6;
  for (int k = 0; k < 6; ++k) {
    Eigen::Vector3d dbg = Eigen::Vector3d::Zero(), dba = Eigen::Vector3d::Zero();
    (k < 3 ? dbg : dba)[k % 3] = h;
    const ImuPreintegrator moved = integrate(samples, bg + dbg, ba + dba);
    const Eigen::Vector3d num_R = geometry::so3_log(Eigen::Matrix3d(pre.delta_R().transpose() * moved.delta_R())) / h;
    const Eigen::Vector3d num_v = (moved.delta_v() - pre.delta_v()) / h;
    const Eigen::Vector3d num_p = (moved.delta_p() - pre.delta_p()) / h;
    const Eigen::Vector3d an_R = k < 3 ? Eigen::Vector3d(pre.dR_dbg().col(k)) : Eigen::Vector3d::Zero();
    const Eigen::Vector3d an_v = k < 3 ? pre.dv_dbg().col(k) : pre.dv_dba().col(k - 3);
    const Eigen::Vector3d an_p = k < 3 ? pre.dp_dbg().col(k) : pre.dp_dba().col(k - 3);
    EXPECT_LT((num_R - an_R).norm(), 1e-4 * std::max(1.0, an_R.norm())) << "dR/db column " << k;
    EXPECT_LT((num_v - an_v).norm(), 1e-4 * std::max(1.0, an_v.norm())) << "dv/db column " << k;
    EXPECT_LT((num_p - an_p).norm(), 1e-4 * std::max(1.0, an_p.norm())) << "dp/db column " << k;
  }
  EXPECT_GT(pre.dp_dbg().norm(), 0.01);  // the motion makes the cross terms non-trivial
}

TEST(Preintegration, BiasCorrectionIsFirstOrderExact) {
  const auto samples = moving_samples(2.0, 1.0);
  const Eigen::Vector3d bg(0.002, -0.001, 0.003), ba(0.02, -0.03, 0.01);
  const Eigen::Vector3d dbg(4e-4, -3e-4, 5e-4), dba(3e-3, 2e-3, -4e-3);
  const ImuPreintegrator pre = integrate(samples, bg, ba);
  const ImuPreintegrator exact = integrate(samples, bg + dbg, ba + dba);
  // Corrected deltas are within the second-order remainder; uncorrected ones are off by the change.
  const double err_v = (pre.delta_v(bg + dbg, ba + dba) - exact.delta_v()).norm();
  const double err_p = (pre.delta_p(bg + dbg, ba + dba) - exact.delta_p()).norm();
  const double err_R = rotation_error_deg(pre.delta_R(bg + dbg), exact.delta_R());
  EXPECT_LT(err_v, 0.01 * (pre.delta_v() - exact.delta_v()).norm());
  EXPECT_LT(err_p, 0.01 * (pre.delta_p() - exact.delta_p()).norm());
  EXPECT_LT(err_R, 0.01 * rotation_error_deg(pre.delta_R(), exact.delta_R()));
}

// Noise-free IMU of the simulated trajectories reproduces the true motion over several keyframe
// intervals: each interval from the true state, and chained from the previous prediction.
void expect_tracks_truth(const sim::Trajectory& trajectory, const char* name) {
  const double interval = 0.5;  // keyframe spacing of a vehicle at 2 m/s and 1 m keyframes
  const double t0 = 0.5;
  imu::ImuState chained = test::true_state(trajectory, t0);
  double worst_single_p = 0.0, worst_single_r = 0.0;
  for (int k = 0; k < 16; ++k) {
    const double ta = t0 + k * interval, tb = ta + interval;
    const ImuPreintegrator pre = integrate(test::ideal_samples(trajectory, ta, tb, kRate, kGravity),
                                           Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
    ASSERT_NEAR(pre.delta_t(), interval, 1e-9);
    const imu::ImuState truth = test::true_state(trajectory, tb);
    const imu::ImuState single = pre.predict(test::true_state(trajectory, ta));
    worst_single_p = std::max(worst_single_p, (single.p - truth.p).norm());
    worst_single_r = std::max(worst_single_r, rotation_error_deg(single.R, truth.R));
    EXPECT_LT((single.v - truth.v).norm(), 2e-4) << name << " interval " << k;
    chained = pre.predict(chained);
    EXPECT_NEAR(chained.t, tb, 1e-9);
  }
  EXPECT_LT(worst_single_p, 1e-4) << name;
  EXPECT_LT(worst_single_r, 2e-3) << name;
  const imu::ImuState truth = test::true_state(trajectory, t0 + 16 * interval);
  EXPECT_LT((chained.p - truth.p).norm(), 0.01) << name << ": 8 s chained";
  EXPECT_LT(rotation_error_deg(chained.R, truth.R), 0.05) << name << ": 8 s chained";
}

TEST(Preintegration, NoiseFreeSimulatedImuMatchesTruth) {
  const sim::Terrain terrain(test::hilly_terrain());
  expect_tracks_truth(sim::Trajectory(test::ground_path(), &terrain), "ground");
  expect_tracks_truth(sim::Trajectory(test::aerial_path(), nullptr), "aerial");
}

TEST(Preintegration, PredictCorrectsForTheStateBias) {
  const sim::Trajectory trajectory(test::aerial_path(), nullptr);
  const Eigen::Vector3d bg(2e-3, -1.5e-3, 1e-3), ba(0.02, -0.015, 0.01);
  auto samples = test::ideal_samples(trajectory, 2.0, 3.0, kRate, kGravity);
  for (auto& s : samples) {
    s.gyro += bg;
    s.accel += ba;
  }
  const ImuPreintegrator pre = integrate(samples, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  imu::ImuState start = test::true_state(trajectory, 2.0);
  const imu::ImuState truth = test::true_state(trajectory, 3.0);
  const double uncorrected = (pre.predict(start).p - truth.p).norm();
  start.bias_g = bg;
  start.bias_a = ba;
  const imu::ImuState corrected = pre.predict(start);
  EXPECT_GT(uncorrected, 5e-3);
  EXPECT_LT((corrected.p - truth.p).norm(), 2e-4);
  EXPECT_LT(rotation_error_deg(corrected.R, truth.R), 2e-3);
  EXPECT_EQ(corrected.bias_g, bg);
}

TEST(Preintegration, CovarianceGrowsAndMatchesMonteCarlo) {
  const auto clean = moving_samples(2.0, 1.0);
  const imu::PreintegrationConfig cfg = config();
  // Covariance grows with every interval.
  ImuPreintegrator pre(cfg);
  double last_trace = 0.0;
  for (const auto& s : clean) {
    (void)pre.add(s);
    if (pre.intervals() > 0) {
      EXPECT_GT(pre.covariance().trace(), last_trace);
      last_trace = pre.covariance().trace();
    }
  }
  const Eigen::LLT<imu::Matrix9d> llt(pre.covariance());
  ASSERT_EQ(llt.info(), Eigen::Success) << "covariance is positive definite";

  // Monte Carlo: white noise per sample of sigma = density * sqrt(rate), as the simulator does.
  const double sg = cfg.noise.gyro_noise_density * std::sqrt(kRate);
  const double sa = cfg.noise.accel_noise_density * std::sqrt(kRate);
  sim::Rng rng(42);
  const int runs = 600;
  imu::Matrix9d empirical = imu::Matrix9d::Zero();
  for (int r = 0; r < runs; ++r) {
    ImuPreintegrator noisy(cfg);
    for (auto s : clean) {
      for (int i = 0; i < 3; ++i) s.gyro[i] += rng.normal(sg);
      for (int i = 0; i < 3; ++i) s.accel[i] += rng.normal(sa);
      (void)noisy.add(s);
    }
    imu::Vector9d e;
    e << geometry::so3_log(Eigen::Matrix3d(pre.delta_R().transpose() * noisy.delta_R())),
        noisy.delta_v() - pre.delta_v(), noisy.delta_p() - pre.delta_p();
    empirical += e * e.transpose() / runs;
  }
  // Diagonal within the sampling spread of 600 runs (about +-6 % one sigma) plus the model's
  // treatment of the shared sample at each interval boundary.
  double lo = 1e9, hi = 0.0;
  for (int i = 0; i < 9; ++i) {
    const double ratio = empirical(i, i) / pre.covariance()(i, i);
    lo = std::min(lo, ratio);
    hi = std::max(hi, ratio);
    EXPECT_NEAR(ratio, 1.0, 0.25) << "diagonal " << i;
  }
  std::printf("Monte Carlo / propagated variance over 1 s: %.3f to %.3f\n", lo, hi);
  // The velocity-position correlation (the largest off-diagonal structure) agrees too.
  for (int i = 0; i < 3; ++i) {
    const double model = pre.covariance()(3 + i, 6 + i) / std::sqrt(pre.covariance()(3 + i, 3 + i) * pre.covariance()(6 + i, 6 + i));
    const double mc = empirical(3 + i, 6 + i) / std::sqrt(empirical(3 + i, 3 + i) * empirical(6 + i, 6 + i));
    EXPECT_NEAR(mc, model, 0.1) << "v-p correlation " << i;
  }
  // Bias random walk covariance of the factor: density^2 * dt.
  EXPECT_NEAR(pre.bias_random_walk_covariance()(0, 0),
              cfg.noise.gyro_bias_random_walk * cfg.noise.gyro_bias_random_walk * pre.delta_t(), 1e-20);
}

TEST(Preintegration, RejectsNonFiniteAndOutOfOrderSamples) {
  ImuPreintegrator pre(config());
  io::ImuSample s;
  s.t = 1.0;
  s.accel = Eigen::Vector3d(0, 0, kGravity);
  EXPECT_EQ(pre.add(s), ImuStatus::Started);
  s.t = 1.005;
  EXPECT_EQ(pre.add(s), ImuStatus::Integrated);
  const imu::Vector9d before_cov = pre.covariance().diagonal();
  const Eigen::Vector3d before_v = pre.delta_v();

  io::ImuSample bad = s;
  bad.t = 1.010;
  bad.accel.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(pre.add(bad), ImuStatus::NonFinite);
  bad = s;
  bad.t = 1.010;
  bad.gyro.z() = std::numeric_limits<double>::infinity();
  EXPECT_EQ(pre.add(bad), ImuStatus::NonFinite);
  bad = s;
  bad.t = 1.001;  // before the last sample
  EXPECT_EQ(pre.add(bad), ImuStatus::OutOfOrder);
  bad.t = 1.005;  // repeated stamp
  EXPECT_EQ(pre.add(bad), ImuStatus::OutOfOrder);
  EXPECT_EQ(pre.intervals(), 1);
  EXPECT_EQ(pre.end_time(), 1.005);
  EXPECT_EQ(pre.covariance().diagonal(), before_cov);
  EXPECT_EQ(pre.delta_v(), before_v);
  // The next good sample bridges the skipped one.
  s.t = 1.015;
  EXPECT_EQ(pre.add(s), ImuStatus::Integrated);
  EXPECT_NEAR(pre.delta_t(), 0.015, 1e-12);
}

TEST(Preintegration, GapThrowsAndLeavesStateUnchanged) {
  ImuPreintegrator pre(config());
  io::ImuSample s;
  s.accel = Eigen::Vector3d(0, 0, kGravity);
  s.t = 0.0;
  (void)pre.add(s);
  s.t = 0.005;
  (void)pre.add(s);
  s.t = 0.005 + 1.2 * config().max_gap;
  try {
    (void)pre.add(s);
    FAIL() << "a gap must throw";
  } catch (const imu::ImuGapError& e) {
    EXPECT_NE(std::string(e.what()).find("gap"), std::string::npos) << e.what();
  }
  EXPECT_EQ(pre.intervals(), 1);
  EXPECT_EQ(pre.end_time(), 0.005);
  // Restarting at the new sample is the caller's way on.
  pre.reset(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  EXPECT_EQ(pre.add(s), ImuStatus::Started);
}

TEST(Preintegration, RejectsBadConfiguration) {
  imu::PreintegrationConfig c = config();
  c.noise.gyro_noise_density = 0.0;
  EXPECT_THROW(ImuPreintegrator{c}, std::invalid_argument);
  c = config();
  c.gravity = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(ImuPreintegrator{c}, std::invalid_argument);
  c = config();
  c.max_gap = -1.0;
  EXPECT_THROW(ImuPreintegrator{c}, std::invalid_argument);
}

TEST(Preintegration, InterpolateSplitsAnIntervalExactly) {
  io::ImuSample a, b;
  a.t = 1.0;
  a.gyro = Eigen::Vector3d(0, 0, 1);
  a.accel = Eigen::Vector3d(1, 0, 9.8);
  b.t = 1.01;
  b.gyro = Eigen::Vector3d(0, 0, 3);
  b.accel = Eigen::Vector3d(3, 0, 9.8);
  const io::ImuSample m = imu::interpolate(a, b, 1.0025);
  EXPECT_NEAR(m.gyro.z(), 1.5, 1e-12);  // a quarter of the way from a to b
  EXPECT_NEAR(m.accel.x(), 1.5, 1e-12);
  EXPECT_THROW(imu::interpolate(a, b, 1.02), imu::ImuError);
  EXPECT_THROW(imu::interpolate(b, a, 1.005), imu::ImuError);
}
