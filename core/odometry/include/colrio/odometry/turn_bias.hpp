#pragma once
// The accelerometer bias change that a tilted map frame looks like when the vehicle turns.
//
// Gravity alignment at rest cannot tell a horizontal accelerometer bias b from a tilt b / g, so
// the first keyframe, and the local map built on it, may be tilted by up to about sigma_b / g;
// scan-to-map registration then holds the attitude to that map. The IMU sees g * tilt + b, so
// while the heading stays the bias estimate absorbs the tilt. A world tilt reads in the body
// frame as a bias of size |g * tilt| in the plane normal to gravity, and turning by dpsi about
// the vertical rotates it by about |g * tilt| * dpsi (a U-turn flips it: twice the tilt). The
// bias random walk of the IMU alone (1e-4 m/s^3/sqrt(Hz) for an MTi-30: about 1 mm/s^2 per
// minute) cannot follow that, and along a poorly registered axis the mismatch integrates into
// a velocity error.
#include <Eigen/Core>

namespace colrio::odometry {

/// Covariance, (m/s^2)^2 in the body frame at the interval's start, to add to the accelerometer
/// bias random walk of an IMU interval over which the body turned by delta_R (body frame at the
/// start to body frame at the end): (sigma * dpsi)^2 in the plane normal to gravity, zero along
/// it, where dpsi is the rotation about the vertical and sigma the standard deviation of
/// |g * tilt| (m/s^2). Zero when the heading does not change (driving straight, pitching over a
/// bump). Throws std::invalid_argument if sigma is negative or not finite.
Eigen::Matrix3d turn_bias_covariance(const Eigen::Matrix3d& world_R_body, const Eigen::Matrix3d& delta_R,
                                     double sigma);

}  // namespace colrio::odometry
