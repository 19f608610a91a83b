#include "colrio/imu/preintegration.hpp"

#include <cmath>
#include <sstream>

#include "colrio/geometry/so3.hpp"

namespace colrio::imu {

using geometry::hat;

const char* to_string(ImuStatus status) {
  switch (status) {
    case ImuStatus::Started: return "started";
    case ImuStatus::Integrated: return "integrated";
    case ImuStatus::NonFinite: return "skipped: non-finite sample";
    case ImuStatus::OutOfOrder: return "skipped: time not increasing";
  }
  return "unknown";
}

namespace {
bool positive_finite(double x) { return std::isfinite(x) && x > 0.0; }
}  // namespace

ImuPreintegrator::ImuPreintegrator(const PreintegrationConfig& config, const Eigen::Vector3d& bias_g,
                                   const Eigen::Vector3d& bias_a)
    : config_(config) {
  const ImuNoise& n = config.noise;
  if (!positive_finite(n.gyro_noise_density) || !positive_finite(n.accel_noise_density) ||
      !positive_finite(n.gyro_bias_random_walk) || !positive_finite(n.accel_bias_random_walk))
    throw std::invalid_argument("imu preintegration: noise densities must be positive and finite");
  if (!positive_finite(config.gravity)) throw std::invalid_argument("imu preintegration: gravity must be positive");
  if (!positive_finite(config.max_gap)) throw std::invalid_argument("imu preintegration: max_gap must be positive");
  reset(bias_g, bias_a);
}

void ImuPreintegrator::reset(const Eigen::Vector3d& bias_g, const Eigen::Vector3d& bias_a) {
  if (!bias_g.allFinite() || !bias_a.allFinite()) throw std::invalid_argument("imu preintegration: non-finite bias");
  bias_g_ = bias_g;
  bias_a_ = bias_a;
  started_ = false;
  intervals_ = 0;
  t_start_ = 0.0;
  last_ = io::ImuSample{};
  dR_.setIdentity();
  dv_.setZero();
  dp_.setZero();
  dR_dbg_.setZero();
  dv_dbg_.setZero();
  dv_dba_.setZero();
  dp_dbg_.setZero();
  dp_dba_.setZero();
  covariance_.setZero();
}

ImuStatus ImuPreintegrator::add(const io::ImuSample& s) {
  if (!std::isfinite(s.t) || !s.gyro.allFinite() || !s.accel.allFinite()) return ImuStatus::NonFinite;
  if (!started_) {
    started_ = true;
    t_start_ = s.t;
    last_ = s;
    return ImuStatus::Started;
  }
  const double dt = s.t - last_.t;
  if (!(dt > 0.0)) return ImuStatus::OutOfOrder;
  if (dt > config_.max_gap) {
    std::ostringstream msg;
    msg << "imu preintegration: gap of " << dt << " s between samples at t = " << last_.t << " and " << s.t
        << " (max_gap " << config_.max_gap << " s)";
    throw ImuGapError(msg.str());
  }

  // Bias-corrected measurements of the interval's two ends.
  const Eigen::Vector3d w = 0.5 * (last_.gyro + s.gyro) - bias_g_;
  const Eigen::Vector3d a0 = last_.accel - bias_a_, a1 = s.accel - bias_a_;
  const Eigen::Vector3d phi = w * dt;
  const Eigen::Matrix3d step = geometry::so3_exp(phi).toRotationMatrix();
  const Eigen::Matrix3d Jr = geometry::so3_right_jacobian(phi);
  const Eigen::Matrix3d R0 = dR_, R1 = dR_ * step;
  const Eigen::Matrix3d R0a0 = R0 * hat(a0), R1a1 = R1 * hat(a1);
  const Eigen::Vector3d acc = 0.5 * (R0 * a0 + R1 * a1);  // mean specific force in frame i

  // Error propagation, error state (dphi, dv, dp): x_{k+1} = A x_k + B (n_g, n_a) with
  //   A = [F 0 0; Av I 0; Ap dt*I I],  B = [Jr*dt 0; Bvg Bva; Bpg Bpa].
  // A is applied block-wise (most of it is identity), twice: A S A^T = (A (A S)^T)^T.
  const Eigen::Matrix3d rot_to_acc = R0a0 + R1a1 * step.transpose();  // d(R0 a0 + R1 a1) / -dphi_k
  const Eigen::Matrix3d F = step.transpose();
  const Eigen::Matrix3d Av = -0.5 * dt * rot_to_acc, Ap = -0.25 * dt * dt * rot_to_acc;
  auto apply_A = [&](const Matrix9d& M) {
    Matrix9d out;
    out.topRows<3>() = F * M.topRows<3>();
    out.middleRows<3>(3) = Av * M.topRows<3>() + M.middleRows<3>(3);
    out.bottomRows<3>() = Ap * M.topRows<3>() + dt * M.middleRows<3>(3) + M.bottomRows<3>();
    return out;
  };
  const Matrix9d AS = apply_A(covariance_);
  covariance_ = apply_A(AS.transpose()).transpose();
  Eigen::Matrix<double, 9, 3> Bg, Ba;
  Bg << Jr * dt, -0.5 * dt * dt * R1a1 * Jr, -0.25 * dt * dt * dt * R1a1 * Jr;
  Ba << Eigen::Matrix3d::Zero(), 0.5 * dt * (R0 + R1), 0.25 * dt * dt * (R0 + R1);
  const double qg = config_.noise.gyro_noise_density * config_.noise.gyro_noise_density / dt;
  const double qa = config_.noise.accel_noise_density * config_.noise.accel_noise_density / dt;
  covariance_.noalias() += qg * Bg * Bg.transpose();
  covariance_.noalias() += qa * Ba * Ba.transpose();

  // Bias Jacobians (old values on the right-hand sides).
  const Eigen::Matrix3d dR_dbg_next = step.transpose() * dR_dbg_ - Jr * dt;
  const Eigen::Matrix3d acc_dbg = -0.5 * (R0a0 * dR_dbg_ + R1a1 * dR_dbg_next);
  const Eigen::Matrix3d acc_dba = -0.5 * (R0 + R1);
  dp_dbg_ += dv_dbg_ * dt + 0.5 * dt * dt * acc_dbg;
  dp_dba_ += dv_dba_ * dt + 0.5 * dt * dt * acc_dba;
  dv_dbg_ += acc_dbg * dt;
  dv_dba_ += acc_dba * dt;
  dR_dbg_ = dR_dbg_next;

  // Deltas.
  dp_ += dv_ * dt + 0.5 * dt * dt * acc;
  dv_ += acc * dt;
  dR_ = R1;
  last_ = s;
  // Products of rotations drift from orthonormal by ~1e-16 each; renormalise now and then.
  if (++intervals_ % 64 == 0) dR_ = Eigen::Quaterniond(dR_).normalized().toRotationMatrix();
  return ImuStatus::Integrated;
}

Eigen::Matrix3d ImuPreintegrator::delta_R(const Eigen::Vector3d& bias_g) const {
  return dR_ * geometry::so3_exp(dR_dbg_ * (bias_g - bias_g_)).toRotationMatrix();
}

Eigen::Vector3d ImuPreintegrator::delta_v(const Eigen::Vector3d& bias_g, const Eigen::Vector3d& bias_a) const {
  return dv_ + dv_dbg_ * (bias_g - bias_g_) + dv_dba_ * (bias_a - bias_a_);
}

Eigen::Vector3d ImuPreintegrator::delta_p(const Eigen::Vector3d& bias_g, const Eigen::Vector3d& bias_a) const {
  return dp_ + dp_dbg_ * (bias_g - bias_g_) + dp_dba_ * (bias_a - bias_a_);
}

Eigen::Matrix<double, 6, 6> ImuPreintegrator::bias_random_walk_covariance() const {
  const double T = delta_t();
  const double g = config_.noise.gyro_bias_random_walk, a = config_.noise.accel_bias_random_walk;
  Eigen::Matrix<double, 6, 6> C = Eigen::Matrix<double, 6, 6>::Zero();
  C.diagonal() << g * g * T, g * g * T, g * g * T, a * a * T, a * a * T, a * a * T;
  return C;
}

ImuState ImuPreintegrator::predict(const ImuState& si) const {
  const double T = delta_t();
  const Eigen::Vector3d g = gravity_vector(config_.gravity);
  ImuState sj = si;
  sj.t = si.t + T;
  sj.R = si.R * delta_R(si.bias_g);
  sj.v = si.v + g * T + si.R * delta_v(si.bias_g, si.bias_a);
  sj.p = si.p + si.v * T + 0.5 * g * T * T + si.R * delta_p(si.bias_g, si.bias_a);
  return sj;
}

io::ImuSample interpolate(const io::ImuSample& a, const io::ImuSample& b, double t) {
  if (!(b.t > a.t) || t < a.t || t > b.t) {
    std::ostringstream msg;
    msg << "imu interpolate: t = " << t << " is not within [" << a.t << ", " << b.t << "]";
    throw ImuError(msg.str());
  }
  const double w = (t - a.t) / (b.t - a.t);  // weight of b: 0 at a, 1 at b
  io::ImuSample s;
  s.t = t;
  s.gyro = (1.0 - w) * a.gyro + w * b.gyro;
  s.accel = (1.0 - w) * a.accel + w * b.accel;
  return s;
}

}  // namespace colrio::imu
