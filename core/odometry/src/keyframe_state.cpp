#include "colrio/odometry/keyframe_state.hpp"

#include "colrio/geometry/so3.hpp"

namespace colrio::odometry {

imu::ImuState retract(const imu::ImuState& x, const Vector15d& d) {
  imu::ImuState y = x;
  y.R = x.R * geometry::so3_exp(d.segment<3>(kRot)).toRotationMatrix();
  y.p += d.segment<3>(kPos);
  y.v += d.segment<3>(kVel);
  y.bias_g += d.segment<3>(kBiasG);
  y.bias_a += d.segment<3>(kBiasA);
  return y;
}

Vector15d local(const imu::ImuState& x, const imu::ImuState& y) {
  Vector15d d;
  d.segment<3>(kRot) = geometry::so3_log(Eigen::Matrix3d(x.R.transpose() * y.R));
  d.segment<3>(kPos) = y.p - x.p;
  d.segment<3>(kVel) = y.v - x.v;
  d.segment<3>(kBiasG) = y.bias_g - x.bias_g;
  d.segment<3>(kBiasA) = y.bias_a - x.bias_a;
  return d;
}

imu::ImuState moved(const imu::ImuState& x, const Eigen::Isometry3d& shift) {
  imu::ImuState y = x;
  y.R = shift.linear() * x.R;
  y.p = shift * x.p;
  y.v = shift.linear() * x.v;
  return y;
}

Matrix15d moved_tangent(const Eigen::Matrix3d& R) {
  Matrix15d T = Matrix15d::Identity();
  T.block<3, 3>(kPos, kPos) = R;
  T.block<3, 3>(kVel, kVel) = R;
  return T;
}

}  // namespace colrio::odometry
