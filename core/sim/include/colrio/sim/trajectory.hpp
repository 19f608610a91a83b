#pragma once
// Smooth robot motion with exact derivatives. A natural cubic spline (C2) through the waypoints,
// parameterised by nominal travel time, is re-timed by a C3 warp sigma(t) that rests, ramps up
// with a smootherstep speed profile, cruises, ramps down and rests again. Orientation follows the
// path heading; its tilt follows the terrain normal (ground vehicles, wheels on the ground) or the
// thrust direction a + g (multirotors). Velocity, acceleration and body angular rate are closed
// form, so noise-free IMU samples integrate back to the true pose.
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "colrio/sim/terrain.hpp"

namespace colrio::sim {

/// C2 natural cubic spline through points at strictly increasing parameters.
class CubicSpline {
 public:
  CubicSpline() = default;
  CubicSpline(std::vector<double> knots, const std::vector<Eigen::Vector3d>& points);

  double begin() const { return knots_.front(); }
  double end() const { return knots_.back(); }
  /// Value and first three derivatives at u (clamped to the knot range).
  void evaluate(double u, Eigen::Vector3d& p, Eigen::Vector3d& d1, Eigen::Vector3d& d2, Eigen::Vector3d& d3) const;

 private:
  std::vector<double> knots_;
  std::vector<Eigen::Vector3d> a_, b_, c_, d_;  // p(u) = a + b s + c s^2 + d s^3, s = u - knot
};

struct MotionState {
  double t = 0.0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();      ///< world, metres
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();      ///< world, m/s
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();  ///< world, m/s^2
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  ///< world_R_body
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();       ///< body frame, rad/s
};

enum class VehicleKind { Ground, Aerial };

/// Roll, pitch and heave of a ground vehicle on ground that gives under its wheels (soil, grass,
/// gravel): each a sum of three sines, scaled by the speed as a fraction of cruise, so it vanishes
/// at rest. Added to the terrain-following pose with its exact derivatives.
struct GroundVibration {
  double tilt = 0.0;   ///< rad, amplitude of roll and of pitch (0 = rigid ground)
  double heave = 0.0;  ///< m, vertical amplitude
  Eigen::Matrix3d omega = Eigen::Matrix3d::Zero();  ///< rad/s; rows roll, pitch, heave; a column per sine
  Eigen::Matrix3d phase = Eigen::Matrix3d::Zero();  ///< rad, as omega
};

struct TrajectorySpec {
  VehicleKind kind = VehicleKind::Ground;
  std::vector<Eigen::Vector3d> waypoints;  ///< ground: z ignored (the terrain decides)
  double speed = 1.5;        ///< m/s, nominal cruise speed (chord length / speed sets the timing)
  double start_time = 0.0;   ///< s, dataset clock at which the robot starts resting
  double rest_before = 2.0;  ///< s standing still at the start (IMU initialisation)
  double ramp = 3.0;         ///< s to reach cruise speed (and to stop)
  double rest_after = 1.0;   ///< s standing still at the end
  double ride_height = 0.5;  ///< ground: body origin above the terrain, metres
  double gravity = 9.80;     ///< aerial: tilt follows a + g
  GroundVibration vibration;  ///< ground only
};

class Trajectory {
 public:
  /// `terrain` must outlive the trajectory (ground vehicles only).
  Trajectory(const TrajectorySpec& spec, const Terrain* terrain);

  const TrajectorySpec& spec() const { return spec_; }
  double start_time() const { return spec_.start_time; }
  double end_time() const { return end_time_; }
  /// Path length along the spline, metres (numerically integrated once).
  double length() const { return length_; }
  /// State at any t (before the start and after the end the robot rests).
  MotionState state(double t) const;

 private:
  void warp(double t, double& s, double& s1, double& s2, double& s3) const;

  TrajectorySpec spec_;
  const Terrain* terrain_;
  CubicSpline spline_;
  double duration_u_ = 0.0;  // spline parameter span
  double ramp_ = 0.0;
  double end_time_ = 0.0;
  double length_ = 0.0;
};

}  // namespace colrio::sim
