#include "colrio/odometry/factors.hpp"

#include <stdexcept>

#include <Eigen/Eigenvalues>

#include "colrio/odometry/information.hpp"

namespace colrio::odometry {

using Eigen::Matrix3d;
using Eigen::Vector3d;
using geometry::hat;
using geometry::so3_right_jacobian;
using geometry::so3_right_jacobian_inverse;

namespace {
Vector3d rotation_error(const Matrix3d& measured, const Matrix3d& estimate) {
  return geometry::so3_log(Matrix3d(measured.transpose() * estimate));
}
void prepare(Jacobians* J, std::size_t states, int rows) {
  if (!J) return;
  J->assign(states, Eigen::MatrixXd::Zero(rows, 15));
}
}  // namespace

ImuFactor::ImuFactor(const imu::ImuPreintegrator& pre, const Matrix3d& extra_accel_bias_covariance)
    : preintegration(pre) {
  if (pre.intervals() < 1 || !(pre.delta_t() > 0.0))
    throw std::invalid_argument("imu factor: the preintegration holds no samples");
  if (!extra_accel_bias_covariance.allFinite() ||
      (extra_accel_bias_covariance - extra_accel_bias_covariance.transpose()).cwiseAbs().maxCoeff() > 1e-12 ||
      extra_accel_bias_covariance.trace() < 0.0 ||
      Eigen::SelfAdjointEigenSolver<Matrix3d>(extra_accel_bias_covariance).eigenvalues().minCoeff() < -1e-12)
    throw std::invalid_argument("imu factor: extra accelerometer bias covariance is not symmetric positive semi-definite");
  // Block diagonal: the white-noise part, the gyro and the accelerometer bias random walks,
  // whitened apart so that their very different scales do not meet in one eigen-decomposition.
  sqrt_information.setZero();
  sqrt_information.topLeftCorner<9, 9>() = sqrt_information_from_covariance(pre.covariance(), 1e300);
  const Eigen::Matrix<double, 6, 6> walk = pre.bias_random_walk_covariance();
  sqrt_information.block<3, 3>(9, 9).diagonal() = walk.topLeftCorner<3, 3>().diagonal().cwiseSqrt().cwiseInverse();
  if (extra_accel_bias_covariance.isZero(0.0)) {
    sqrt_information.bottomRightCorner<3, 3>().diagonal() =
        walk.bottomRightCorner<3, 3>().diagonal().cwiseSqrt().cwiseInverse();
  } else {
    const Matrix3d accel = walk.bottomRightCorner<3, 3>() + extra_accel_bias_covariance;
    sqrt_information.bottomRightCorner<3, 3>() = sqrt_information_from_covariance(accel, 1e300);
  }
}

Eigen::VectorXd ImuFactor::evaluate(const StateRefs& x, Jacobians* jacobians) const {
  const imu::ImuState& i = *x[0];
  const imu::ImuState& j = *x[1];
  const imu::ImuPreintegrator& pre = preintegration;
  const double T = pre.delta_t();
  const Vector3d g = imu::gravity_vector(pre.config().gravity);
  const Vector3d dbg = i.bias_g - pre.bias_g();
  const Matrix3d dR = pre.delta_R(i.bias_g);
  const Matrix3d RiT = i.R.transpose();
  const Vector3d v_term = RiT * (j.v - i.v - g * T);
  const Vector3d p_term = RiT * (j.p - i.p - i.v * T - 0.5 * g * T * T);

  Eigen::Matrix<double, 15, 1> r;
  const Vector3d rR = rotation_error(dR, RiT * j.R);
  r.segment<3>(0) = rR;
  r.segment<3>(3) = v_term - pre.delta_v(i.bias_g, i.bias_a);
  r.segment<3>(6) = p_term - pre.delta_p(i.bias_g, i.bias_a);
  r.segment<3>(9) = j.bias_g - i.bias_g;
  r.segment<3>(12) = j.bias_a - i.bias_a;

  if (jacobians) {
    prepare(jacobians, 2, kDim);
    Eigen::MatrixXd& Ji = (*jacobians)[0];
    Eigen::MatrixXd& Jj = (*jacobians)[1];
    const Matrix3d Jr_inv = so3_right_jacobian_inverse(rR);
    const Matrix3d I = Matrix3d::Identity();
    // Rotation residual.
    Ji.block<3, 3>(0, kRot) = -Jr_inv * j.R.transpose() * i.R;
    Ji.block<3, 3>(0, kBiasG) = -Jr_inv * geometry::so3_exp(rR).toRotationMatrix().transpose() *
                                so3_right_jacobian(pre.dR_dbg() * dbg) * pre.dR_dbg();
    Jj.block<3, 3>(0, kRot) = Jr_inv;
    // Velocity residual.
    Ji.block<3, 3>(3, kRot) = hat(v_term);
    Ji.block<3, 3>(3, kVel) = -RiT;
    Ji.block<3, 3>(3, kBiasG) = -pre.dv_dbg();
    Ji.block<3, 3>(3, kBiasA) = -pre.dv_dba();
    Jj.block<3, 3>(3, kVel) = RiT;
    // Position residual.
    Ji.block<3, 3>(6, kRot) = hat(p_term);
    Ji.block<3, 3>(6, kPos) = -RiT;
    Ji.block<3, 3>(6, kVel) = -RiT * T;
    Ji.block<3, 3>(6, kBiasG) = -pre.dp_dbg();
    Ji.block<3, 3>(6, kBiasA) = -pre.dp_dba();
    Jj.block<3, 3>(6, kPos) = RiT;
    // Bias random walk.
    Ji.block<3, 3>(9, kBiasG) = -I;
    Jj.block<3, 3>(9, kBiasG) = I;
    Ji.block<3, 3>(12, kBiasA) = -I;
    Jj.block<3, 3>(12, kBiasA) = I;
    Ji = sqrt_information * Ji;
    Jj = sqrt_information * Jj;
  }
  return sqrt_information * r;
}

PoseMeasurement PoseMeasurement::from_covariance(const Eigen::Isometry3d& pose, const geometry::Matrix6d& covariance) {
  return {pose, sqrt_information_from_covariance(covariance)};
}

PoseMeasurement PoseMeasurement::from_information(const Eigen::Isometry3d& pose,
                                                  const geometry::Matrix6d& information) {
  return {pose, sqrt_information_from_information(information)};
}

PoseMeasurement PoseMeasurement::to_body(const Eigen::Isometry3d& body_T_lidar) const {
  // Ad(X)^-1 = Ad(X^-1) = [R^T 0; -R^T hat(t) R^T] for X = (R, t), tangent (rotation, translation).
  const Matrix3d RT = body_T_lidar.linear().transpose();
  geometry::Matrix6d ad_inv = geometry::Matrix6d::Zero();
  ad_inv.topLeftCorner<3, 3>() = RT;
  ad_inv.bottomRightCorner<3, 3>() = RT;
  ad_inv.bottomLeftCorner<3, 3>() = -RT * hat(body_T_lidar.translation());
  return {pose * body_T_lidar.inverse(), sqrt_information * ad_inv};
}

Eigen::VectorXd PoseFactor::evaluate(const StateRefs& x, Jacobians* jacobians) const {
  const imu::ImuState& s = *x[0];
  const Matrix3d Rm = measurement.pose.linear();
  geometry::Vector6d r;
  r.head<3>() = rotation_error(Rm, s.R);
  r.tail<3>() = Rm.transpose() * (s.p - measurement.pose.translation());
  if (jacobians) {
    prepare(jacobians, 1, kDim);
    Eigen::MatrixXd& J = (*jacobians)[0];
    J.block<3, 3>(0, kRot) = so3_right_jacobian_inverse(r.head<3>());
    J.block<3, 3>(3, kPos) = Rm.transpose();
    J = measurement.sqrt_information * J;
  }
  return measurement.sqrt_information * r;
}

Eigen::VectorXd RelativePoseFactor::evaluate(const StateRefs& x, Jacobians* jacobians) const {
  const imu::ImuState& i = *x[0];
  const imu::ImuState& j = *x[1];
  const Matrix3d Rm = measurement.pose.linear();
  const Matrix3d RiT = i.R.transpose();
  const Vector3d dp = RiT * (j.p - i.p);
  geometry::Vector6d r;
  r.head<3>() = rotation_error(Rm, RiT * j.R);
  r.tail<3>() = Rm.transpose() * (dp - measurement.pose.translation());
  if (jacobians) {
    prepare(jacobians, 2, kDim);
    Eigen::MatrixXd& Ji = (*jacobians)[0];
    Eigen::MatrixXd& Jj = (*jacobians)[1];
    const Matrix3d Jr_inv = so3_right_jacobian_inverse(r.head<3>());
    Ji.block<3, 3>(0, kRot) = -Jr_inv * j.R.transpose() * i.R;
    Jj.block<3, 3>(0, kRot) = Jr_inv;
    Ji.block<3, 3>(3, kRot) = Rm.transpose() * hat(dp);
    Ji.block<3, 3>(3, kPos) = -Rm.transpose() * RiT;
    Jj.block<3, 3>(3, kPos) = Rm.transpose() * RiT;
    Ji = measurement.sqrt_information * Ji;
    Jj = measurement.sqrt_information * Jj;
  }
  return measurement.sqrt_information * r;
}

namespace {
// d (x (-) x0) / d delta at x: the inverse right Jacobian on the rotation block, identity elsewhere.
Matrix15d local_jacobian(const Vector15d& offset) {
  Matrix15d J = Matrix15d::Identity();
  J.block<3, 3>(kRot, kRot) = so3_right_jacobian_inverse(offset.segment<3>(kRot));
  return J;
}
}  // namespace

Eigen::VectorXd StatePrior::evaluate(const StateRefs& x, Jacobians* jacobians) const {
  const Vector15d offset = local(mean, *x[0]);
  if (jacobians) {
    prepare(jacobians, 1, kDim);
    (*jacobians)[0] = sqrt_information * local_jacobian(offset);
  }
  return sqrt_information * offset;
}

Eigen::VectorXd MarginalPrior::evaluate(const StateRefs& x, Jacobians* jacobians) const {
  const std::size_t n = linearisation.size();
  Eigen::VectorXd offset(15 * n);
  for (std::size_t k = 0; k < n; ++k) offset.segment<15>(15 * k) = local(linearisation[k], *x[k]);
  if (jacobians) {
    prepare(jacobians, n, dimension());
    for (std::size_t k = 0; k < n; ++k)
      (*jacobians)[k] = J.middleCols<15>(15 * k) * local_jacobian(offset.segment<15>(15 * k));
  }
  return J * offset + r0;
}

StatePrior StatePrior::moved(const Eigen::Isometry3d& shift) const {
  return {odometry::moved(mean, shift), sqrt_information * moved_tangent(shift.linear().transpose())};
}

MarginalPrior MarginalPrior::moved(const Eigen::Isometry3d& shift) const {
  MarginalPrior m = *this;
  const Matrix15d back = moved_tangent(shift.linear().transpose());
  for (std::size_t k = 0; k < linearisation.size(); ++k) {
    m.linearisation[k] = odometry::moved(linearisation[k], shift);
    m.J.middleCols<15>(static_cast<Eigen::Index>(15 * k)) = J.middleCols<15>(static_cast<Eigen::Index>(15 * k)) * back;
  }
  return m;
}

}  // namespace colrio::odometry
