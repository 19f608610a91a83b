// Trajectories have exact derivatives: noise-free IMU samples integrated from the true initial
// state reproduce the true pose, and v, a, omega match numerical differentiation.
#include <gtest/gtest.h>

#include <cmath>

#include "colrio/geometry/so3.hpp"
#include "colrio/sim/imu.hpp"
#include "colrio/sim/trajectory.hpp"

#include "test_paths.hpp"

using namespace colrio::sim;
using colrio::test::hilly_terrain;

namespace {

// Trapezoidal integration of body rates and specific force in the world frame: second order, no
// knowledge of the trajectory beyond the initial state.
void integrate_and_compare(const Trajectory& traj, double t0, double seconds) {
  const double rate = 200.0, dt = 1.0 / rate, g = 9.80;
  const Eigen::Vector3d gravity(0, 0, -g);
  MotionState s0 = traj.state(t0);
  Eigen::Quaterniond q = s0.orientation;
  Eigen::Vector3d p = s0.position, v = s0.velocity;
  auto m0 = ideal_imu(s0, g);
  const int steps = static_cast<int>(seconds * rate);
  double max_p = 0.0, max_r = 0.0;
  for (int k = 1; k <= steps; ++k) {
    const MotionState s1 = traj.state(t0 + k * dt);
    const auto m1 = ideal_imu(s1, g);
    const Eigen::Quaterniond q1 = q * colrio::geometry::so3_exp(0.5 * (m0.gyro + m1.gyro) * dt);
    const Eigen::Vector3d a0 = q * m0.accel + gravity, a1 = q1 * m1.accel + gravity;
    p += v * dt + (2.0 * a0 + a1) / 6.0 * dt * dt;
    v += 0.5 * (a0 + a1) * dt;
    q = q1.normalized();
    m0 = m1;
    max_p = std::max(max_p, (p - s1.position).norm());
    max_r = std::max(max_r, q.angularDistance(s1.orientation));
  }
  EXPECT_LT(max_p, 0.01) << "position drift over " << seconds << " s";
  EXPECT_LT(max_r, 0.1 * M_PI / 180.0) << "rotation drift over " << seconds << " s";
}

void compare_numeric_derivatives(const Trajectory& traj) {
  const double h = 1e-5;
  for (double t = 0.5; t < traj.end_time(); t += 0.37) {
    const MotionState s = traj.state(t), a = traj.state(t - h), b = traj.state(t + h);
    EXPECT_LT((s.velocity - (b.position - a.position) / (2 * h)).norm(), 1e-6) << t;
    EXPECT_LT((s.acceleration - (b.velocity - a.velocity) / (2 * h)).norm(), 1e-5) << t;
    // omega_body = vee(R^T dR/dt)
    const Eigen::Vector3d w = colrio::geometry::so3_log(a.orientation.conjugate() * b.orientation) / (2 * h);
    EXPECT_LT((s.angular_velocity - w).norm(), 1e-5) << t;
  }
}

}  // namespace

TEST(Trajectory, GroundVehicleFollowsTerrain) {
  const Terrain terrain(hilly_terrain());
  const TrajectorySpec spec = colrio::test::ground_path();
  const Trajectory traj(spec, &terrain);
  for (double t = 0.0; t < traj.end_time(); t += 0.5) {
    const MotionState s = traj.state(t);
    const auto d = terrain.derivatives(s.position.x(), s.position.y());
    EXPECT_NEAR(s.position.z(), d.h + spec.ride_height, 1e-9);
    // Body z is the terrain normal: roll and pitch follow the ground.
    const Eigen::Vector3d normal = Eigen::Vector3d(-d.gradient.x(), -d.gradient.y(), 1.0).normalized();
    EXPECT_GT((s.orientation * Eigen::Vector3d::UnitZ()).dot(normal), 1.0 - 1e-12);
    // The body x axis points along the velocity while moving.
    if (s.velocity.norm() > 0.1) {
      EXPECT_GT((s.orientation * Eigen::Vector3d::UnitX()).dot(s.velocity.normalized()), 0.999);
    }
  }
  EXPECT_NEAR(traj.state(0.0).velocity.norm(), 0.0, 1e-12);
  EXPECT_NEAR(traj.state(traj.end_time()).velocity.norm(), 0.0, 1e-12);
  EXPECT_GT(traj.length(), 40.0);
}

TEST(Trajectory, DerivativesAreExact) {
  const Terrain terrain(hilly_terrain());
  compare_numeric_derivatives(Trajectory(colrio::test::ground_path(), &terrain));
  compare_numeric_derivatives(Trajectory(colrio::test::aerial_path(), nullptr));
}

TEST(Trajectory, NoiseFreeImuIntegratesToTruthGround) {
  const Terrain terrain(hilly_terrain());
  const Trajectory traj(colrio::test::ground_path(), &terrain);
  integrate_and_compare(traj, 0.5, 10.0);  // through the start ramp and two turns
}

TEST(Trajectory, NoiseFreeImuIntegratesToTruthAerial) {
  const Trajectory traj(colrio::test::aerial_path(), nullptr);
  integrate_and_compare(traj, 0.5, 10.0);
  // A multirotor tilts with its acceleration: body z along a + g.
  const MotionState s = traj.state(4.0);
  const Eigen::Vector3d thrust = (s.acceleration + Eigen::Vector3d(0, 0, 9.80)).normalized();
  EXPECT_GT((s.orientation * Eigen::Vector3d::UnitZ()).dot(thrust), 1.0 - 1e-12);
}

TEST(Imu, NoiseStatisticsMatchDensities) {
  colrio::io::ImuInfo info;  // MTi-30 defaults
  ImuSimulator imu(info, 9.80, Rng(7));
  MotionState rest;  // at rest, level
  const int n = 20000;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero(), sum2 = Eigen::Vector3d::Zero();
  for (int k = 0; k < n; ++k) {
    rest.t = k / info.rate_hz;
    const auto m = imu.measure(rest);
    const Eigen::Vector3d e = m.gyro - imu.gyro_bias();
    sum += e;
    sum2 += e.cwiseProduct(e);
  }
  const double expected = info.gyro_noise_density * std::sqrt(info.rate_hz);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(std::sqrt(sum2[i] / n), expected, 0.1 * expected);
  const auto m = ideal_imu(rest, 9.80);
  EXPECT_NEAR(m.accel.z(), 9.80, 1e-12);  // specific force reads +g at rest
}

// Ground that gives under the wheels (Realism::ground_tilt_deg / _heave_m): the vibration keeps
// the derivatives exact, so noise-free IMU samples still integrate to the true pose; it shakes the
// body while it moves and vanishes at rest.
TEST(Trajectory, GroundVibrationKeepsTheDerivativesExactAndVanishesAtRest) {
  const Terrain terrain(hilly_terrain());
  TrajectorySpec spec = colrio::test::ground_path();
  const Trajectory rigid(spec, &terrain);
  spec.vibration.tilt = 0.3 * M_PI / 180.0;
  spec.vibration.heave = 0.005;
  for (int axis = 0; axis < 3; ++axis)
    for (int k = 0; k < 3; ++k) {
      spec.vibration.omega(axis, k) = 2.0 * M_PI * (2.0 + 3.0 * k + 0.7 * axis);
      spec.vibration.phase(axis, k) = 0.4 * k + axis;
    }
  const Trajectory shaken(spec, &terrain);
  compare_numeric_derivatives(shaken);
  integrate_and_compare(shaken, 0.5, 10.0);
  // At rest (before the start ramp) the pose is the rigid one.
  EXPECT_LT(shaken.state(0.5).orientation.angularDistance(rigid.state(0.5).orientation), 1e-12);
  EXPECT_NEAR(shaken.state(0.5).position.z(), rigid.state(0.5).position.z(), 1e-12);
  // While cruising it tilts by up to about the amplitude and rocks at several rad/s.
  double max_tilt = 0.0, max_rate = 0.0;
  for (double t = 6.0; t < 12.0; t += 0.005) {
    max_tilt = std::max(max_tilt, shaken.state(t).orientation.angularDistance(rigid.state(t).orientation));
    max_rate = std::max(max_rate, (shaken.state(t).angular_velocity - rigid.state(t).angular_velocity).norm());
  }
  EXPECT_GT(max_tilt, 0.5 * spec.vibration.tilt);
  EXPECT_LT(max_tilt, 3.0 * spec.vibration.tilt);
  EXPECT_GT(max_rate, 0.05);
}
