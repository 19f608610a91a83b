#pragma once
// A smoothing problem with known truth for the smoother tests and `colrio_bench imu`: keyframes
// every `spacing` seconds along the simulated aerial path, noisy biased IMU between them (the
// MTi-30 model of core/sim), noisy relative and absolute LiDAR-like pose measurements, and a
// prior on the first keyframe.
#include <cstdint>
#include <vector>

#include "../imu/sim_motion.hpp"
#include "colrio/geometry/so3.hpp"
#include "colrio/imu/preintegration.hpp"
#include "colrio/odometry/factors.hpp"
#include "colrio/odometry/fixed_lag_smoother.hpp"
#include "colrio/sim/imu.hpp"
#include "colrio/sim/random.hpp"

namespace colrio::test {

struct SyntheticWindow {
  std::vector<imu::ImuState> truth;                   ///< per keyframe, with the true biases
  std::vector<imu::ImuPreintegrator> imu;             ///< keyframe k-1 to k (index k-1)
  std::vector<odometry::PoseMeasurement> relative;    ///< keyframe k-1 to k (index k-1)
  std::vector<odometry::PoseMeasurement> absolute;    ///< per keyframe
  odometry::StatePrior prior;                         ///< on keyframe 0
  imu::PreintegrationConfig imu_config;
};

struct SyntheticWindowOptions {
  int keyframes = 15;
  double spacing = 0.5;       ///< s between keyframes
  double start = 2.0;         ///< s on the aerial path (moving, turning, climbing)
  double rotation_sigma = 0.005;    ///< rad, pose measurement noise
  double translation_sigma = 0.03;  ///< m
  std::uint64_t seed = 3;
};

inline Eigen::Isometry3d pose_of(const imu::ImuState& s) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = s.R;
  T.translation() = s.p;
  return T;
}

// T * (Exp(n_rot), n_trans) with n ~ N(0, diag(sigma^2)).
inline Eigen::Isometry3d perturb(const Eigen::Isometry3d& T, double rot_sigma, double trans_sigma, sim::Rng& rng) {
  const Eigen::Vector3d nr(rng.normal(rot_sigma), rng.normal(rot_sigma), rng.normal(rot_sigma));
  const Eigen::Vector3d nt(rng.normal(trans_sigma), rng.normal(trans_sigma), rng.normal(trans_sigma));
  Eigen::Isometry3d out = T;
  out.linear() = T.linear() * geometry::so3_exp(nr).toRotationMatrix();
  out.translation() = T.translation() + out.linear() * nt;
  return out;
}

inline SyntheticWindow make_synthetic_window(const SyntheticWindowOptions& o = {}) {
  static const sim::Trajectory trajectory(aerial_path(), nullptr);
  io::ImuInfo info;  // MTi-30 densities
  info.gyro_bias_initial_sigma = 2e-3;
  info.accel_bias_initial_sigma = 2e-2;
  const double gravity = 9.80;
  sim::ImuSimulator imu(info, gravity, sim::Rng(o.seed, 1));
  sim::Rng rng(o.seed, 2);

  SyntheticWindow w;
  w.imu_config.gravity = gravity;
  w.imu_config.noise = imu::ImuNoise::from_info(info);
  geometry::Matrix6d pose_cov = geometry::Matrix6d::Zero();
  pose_cov.diagonal() << Eigen::Vector3d::Constant(o.rotation_sigma * o.rotation_sigma),
      Eigen::Vector3d::Constant(o.translation_sigma * o.translation_sigma);

  // IMU samples at 200 Hz; keyframes fall on samples.
  const int per_keyframe = static_cast<int>(std::lround(o.spacing * info.rate_hz));
  imu::ImuPreintegrator pre(w.imu_config);
  for (int s = 0; s <= per_keyframe * (o.keyframes - 1); ++s) {
    const double t = o.start + s / info.rate_hz;
    const Eigen::Vector3d bg = imu.gyro_bias(), ba = imu.accel_bias();  // in effect for this sample
    const io::ImuSample m = imu.measure(trajectory.state(t));
    (void)pre.add(m);
    if (s % per_keyframe != 0) continue;
    imu::ImuState truth = true_state(trajectory, t);
    truth.bias_g = bg;
    truth.bias_a = ba;
    w.truth.push_back(truth);
    if (s > 0) w.imu.push_back(pre);
    pre.reset(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
    (void)pre.add(m);
  }
  for (int k = 0; k < o.keyframes; ++k) {
    w.absolute.push_back(odometry::PoseMeasurement::from_covariance(
        perturb(pose_of(w.truth[k]), o.rotation_sigma, o.translation_sigma, rng), pose_cov));
    if (k > 0) {
      const Eigen::Isometry3d rel = pose_of(w.truth[k - 1]).inverse() * pose_of(w.truth[k]);
      w.relative.push_back(odometry::PoseMeasurement::from_covariance(
          perturb(rel, 0.2 * o.rotation_sigma, 0.2 * o.translation_sigma, rng), pose_cov * 0.04));
    }
  }
  // Prior on the first keyframe: the pose to the measurement accuracy, velocity to 0.1 m/s,
  // biases to their turn-on spread; the mean is the truth perturbed by that much.
  odometry::Vector15d sigma;
  sigma << Eigen::Vector3d::Constant(o.rotation_sigma), Eigen::Vector3d::Constant(o.translation_sigma),
      Eigen::Vector3d::Constant(0.1), Eigen::Vector3d::Constant(info.gyro_bias_initial_sigma),
      Eigen::Vector3d::Constant(info.accel_bias_initial_sigma);
  odometry::Vector15d noise;
  for (int i = 0; i < 15; ++i) noise[i] = rng.normal(sigma[i]);
  w.prior.mean = odometry::retract(w.truth[0], noise);
  w.prior.mean.bias_g.setZero();  // the turn-on bias is not known: prior mean zero
  w.prior.mean.bias_a.setZero();
  w.prior.sqrt_information = sigma.cwiseInverse().asDiagonal();
  return w;
}

/// The initial guess of keyframe k: the IMU prediction from the estimate of keyframe k - 1.
inline imu::ImuState initial_guess(const SyntheticWindow& w, odometry::Key k, const imu::ImuState* previous) {
  imu::ImuState guess = previous ? w.imu[k - 1].predict(*previous) : w.prior.mean;
  guess.t = w.truth[k].t;
  return guess;
}

/// Keyframe k with its factors: the prior (k = 0) or the IMU and relative pose factors from
/// k - 1, and its absolute pose.
inline void add_keyframe(odometry::FixedLagSmoother& smoother, const SyntheticWindow& w, odometry::Key k) {
  smoother.add_keyframe(k, initial_guess(w, k, k > 0 ? &smoother.state(k - 1) : nullptr));
  if (k == 0) smoother.add_state_prior(0, w.prior);
  else {
    smoother.add_imu(k - 1, k, w.imu[k - 1]);
    smoother.add_relative_pose(k - 1, k, w.relative[k - 1]);
  }
  smoother.add_pose(k, w.absolute[k]);
}

}  // namespace colrio::test
