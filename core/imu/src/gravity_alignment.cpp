#include "colrio/imu/gravity_alignment.hpp"

#include <cmath>
#include <sstream>

#include "colrio/imu/preintegration.hpp"

namespace colrio::imu {

Eigen::Matrix3d attitude_from_gravity(const Eigen::Vector3d& up) {
  const double roll = std::atan2(up.y(), up.z());
  const double pitch = std::atan2(-up.x(), std::hypot(up.y(), up.z()));
  return (Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

GravityAlignment align_gravity(const std::vector<io::ImuSample>& samples, const GravityAlignmentConfig& config) {
  auto fail = [](const std::string& what) { throw ImuError("gravity alignment: " + what); };
  if (samples.size() < config.min_samples) {
    fail("need at least " + std::to_string(config.min_samples) + " samples at rest, got " +
         std::to_string(samples.size()));
  }
  Eigen::Vector3d sum_a = Eigen::Vector3d::Zero(), sum_g = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < samples.size(); ++k) {
    const auto& s = samples[k];
    if (!std::isfinite(s.t) || !s.gyro.allFinite() || !s.accel.allFinite())
      fail("sample " + std::to_string(k) + " is not finite");
    if (k > 0 && !(s.t > samples[k - 1].t)) fail("time does not increase at sample " + std::to_string(k));
    sum_a += s.accel;
    sum_g += s.gyro;
  }
  const double n = static_cast<double>(samples.size());
  GravityAlignment out;
  out.samples = samples.size();
  out.mean_accel = sum_a / n;
  const Eigen::Vector3d mean_gyro = sum_g / n;
  Eigen::Vector3d var_a = Eigen::Vector3d::Zero(), var_g = Eigen::Vector3d::Zero();
  for (const auto& s : samples) {
    var_a += (s.accel - out.mean_accel).cwiseAbs2();
    var_g += (s.gyro - mean_gyro).cwiseAbs2();
  }
  out.accel_std = (var_a / n).cwiseSqrt();
  out.gyro_std = (var_g / n).cwiseSqrt();

  std::ostringstream msg;
  if (out.accel_std.maxCoeff() > config.max_accel_std) {
    msg << "not at rest: accelerometer spread " << out.accel_std.maxCoeff() << " m/s^2 > " << config.max_accel_std;
    fail(msg.str());
  }
  if (out.gyro_std.maxCoeff() > config.max_gyro_std) {
    msg << "not at rest: gyro spread " << out.gyro_std.maxCoeff() << " rad/s > " << config.max_gyro_std;
    fail(msg.str());
  }
  const double magnitude = out.mean_accel.norm();
  if (std::fabs(magnitude - config.gravity) > config.max_gravity_error) {
    msg << "mean specific force " << magnitude << " m/s^2 is not gravity (" << config.gravity << ")";
    fail(msg.str());
  }
  out.state.t = samples.back().t;
  out.state.R = attitude_from_gravity(out.mean_accel);
  out.state.bias_g = mean_gyro;
  return out;
}

}  // namespace colrio::imu
