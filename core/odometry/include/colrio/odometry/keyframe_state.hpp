#pragma once
// The smoother's variable per keyframe is an imu::ImuState. Its 15-dim tangent is ordered
// (rotation, position, velocity, gyro bias, accel bias), rotation first as in geometry's SE(3)
// tangent; the rotation is perturbed on the right (body frame), everything else additively in its
// own frame (position and velocity in the world):
//   R Exp(d_rot), p + d_p, v + d_v, bg + d_bg, ba + d_ba.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "colrio/imu/imu_state.hpp"

namespace colrio::odometry {

using Vector15d = Eigen::Matrix<double, 15, 1>;
using Matrix15d = Eigen::Matrix<double, 15, 15>;

/// Tangent block offsets.
enum StateBlock : int { kRot = 0, kPos = 3, kVel = 6, kBiasG = 9, kBiasA = 12 };

/// x (+) delta.
imu::ImuState retract(const imu::ImuState& x, const Vector15d& delta);
/// y (-) x: the delta with retract(x, delta) == y.
Vector15d local(const imu::ImuState& x, const imu::ImuState& y);

/// The state seen from a frame moved by `shift` (new_T_old): pose shift * (R, p), velocity
/// rotated; the biases are the body's and stay.
imu::ImuState moved(const imu::ImuState& x, const Eigen::Isometry3d& shift);
/// How a tangent offset y (-) x reads in that frame: T (y (-) x) with T the rotation `R` of the
/// shift on the position and velocity blocks, the identity elsewhere (the rotation is perturbed in
/// the body and does not see the frame).
Matrix15d moved_tangent(const Eigen::Matrix3d& R);

}  // namespace colrio::odometry
