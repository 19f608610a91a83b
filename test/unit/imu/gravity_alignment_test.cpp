// Gravity alignment from samples at rest: roll, pitch and gyro bias, and refusal when moving.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "colrio/geometry/so3.hpp"
#include "colrio/imu/gravity_alignment.hpp"
#include "colrio/imu/preintegration.hpp"
#include "colrio/sim/imu.hpp"
#include "sim_motion.hpp"

using namespace colrio;

namespace {

std::vector<io::ImuSample> rest_samples(const Eigen::Quaterniond& attitude, std::size_t n, double yaw_rate = 0.0) {
  io::ImuInfo info;  // MTi-30 noise
  info.gyro_bias_initial_sigma = 2e-3;
  sim::ImuSimulator imu(info, 9.80, sim::Rng(11));
  std::vector<io::ImuSample> out;
  sim::MotionState s;
  s.orientation = attitude;
  s.angular_velocity = Eigen::Vector3d(0, 0, yaw_rate);
  for (std::size_t k = 0; k < n; ++k) {
    s.t = k / info.rate_hz;
    out.push_back(imu.measure(s));
  }
  return out;
}

}  // namespace

TEST(GravityAlignment, RecoversRollPitchAndGyroBias) {
  const Eigen::Quaterniond truth(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(0.08, Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(-0.05, Eigen::Vector3d::UnitX()));
  const auto samples = rest_samples(truth, 400);
  const imu::GravityAlignment a = imu::align_gravity(samples);
  // Gravity direction in the body frame agrees (yaw is free).
  const Eigen::Vector3d up_true = truth.conjugate() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d up_est = a.state.R.transpose() * Eigen::Vector3d::UnitZ();
  EXPECT_LT(std::acos(std::min(1.0, up_true.dot(up_est))) * 180.0 / M_PI, 0.02);
  // Yaw of the estimate is zero: its body x axis has no world y component.
  EXPECT_NEAR((a.state.R * Eigen::Vector3d::UnitX()).y(), 0.0, 1e-12);
  // The gyro bias is the simulator's turn-on bias (plus its tiny random walk) to within four
  // standard errors of a mean of 400 white-noise samples.
  io::ImuInfo info;
  info.gyro_bias_initial_sigma = 2e-3;
  sim::ImuSimulator reference(info, 9.80, sim::Rng(11));
  const double standard_error = info.gyro_noise_density * std::sqrt(info.rate_hz) / std::sqrt(400.0);
  for (int i = 0; i < 3; ++i) EXPECT_LT(std::fabs(a.state.bias_g[i] - reference.gyro_bias()[i]), 4 * standard_error);
  EXPECT_GT(reference.gyro_bias().norm(), 10 * standard_error);  // a real bias, not noise
  EXPECT_EQ(a.state.t, samples.back().t);
  EXPECT_EQ(a.samples, 400u);
}

TEST(GravityAlignment, RefusesMotionAndBadSamples) {
  const Eigen::Quaterniond level = Eigen::Quaterniond::Identity();
  EXPECT_THROW(imu::align_gravity(rest_samples(level, 50)), imu::ImuError);  // too few
  auto moving = rest_samples(level, 400);
  for (std::size_t k = 0; k < moving.size(); ++k) moving[k].accel.x() += std::sin(k * 0.1);  // shaking
  EXPECT_THROW(imu::align_gravity(moving), imu::ImuError);
  auto nan = rest_samples(level, 400);
  nan[17].gyro.y() = std::numeric_limits<double>::quiet_NaN();
  try {
    imu::align_gravity(nan);
    FAIL();
  } catch (const imu::ImuError& e) {
    EXPECT_NE(std::string(e.what()).find("sample 17"), std::string::npos) << e.what();
  }
  auto backwards = rest_samples(level, 400);
  backwards[30].t = backwards[28].t;
  EXPECT_THROW(imu::align_gravity(backwards), imu::ImuError);
  auto heavy = rest_samples(level, 400);
  for (auto& s : heavy) s.accel *= 1.2;  // 11.8 m/s^2 is not gravity
  EXPECT_THROW(imu::align_gravity(heavy), imu::ImuError);
}

TEST(GravityAlignment, AttitudeFromGravityIsConsistent) {
  for (const Eigen::Vector3d& up : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.1, -0.2, 0.97),
                                   Eigen::Vector3d(-0.3, 0.4, 0.8)}) {
    const Eigen::Matrix3d R = imu::attitude_from_gravity(up);
    EXPECT_LT((R.transpose() * Eigen::Vector3d::UnitZ() - up.normalized()).norm(), 1e-12);
  }
}
