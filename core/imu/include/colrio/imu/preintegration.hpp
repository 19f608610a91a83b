#pragma once
// IMU preintegration on the manifold (Forster, Carlone, Dellaert, Scaramuzza, "On-Manifold
// Preintegration for Real-Time Visual-Inertial Odometry", T-RO 2017).
//
// Between two keyframes i and j the samples are summarised, independently of the states, by
//   dR = R_i^T R_j,  dv = R_i^T (v_j - v_i - g dt),  dp = R_i^T (p_j - p_i - v_i dt - g dt^2 / 2)
// computed at a fixed linearisation bias. A different bias b = b_lin + db is applied to first order
// with the bias Jacobians (dR Exp(J_R^g db_g), dv + J_v^g db_g + J_v^a db_a, ...), so a bias update
// in the smoother never needs the samples again.
//
// Each interval between consecutive samples uses the mean of its two samples (midpoint rule) for
// the rotation, and the mean of the two rotated specific forces for velocity and position. The
// 9x9 covariance of (dR, dv, dp) in that order (rotation error on the right: dR_true Exp(e)) is
// propagated with the white-noise densities, discretised as density^2 / dt per interval. The bias
// random walk is not part of this covariance: it belongs to the factor's bias residual
// (bias_random_walk_covariance()).
#include <stdexcept>

#include <Eigen/Core>

#include "colrio/imu/imu_state.hpp"
#include "colrio/io/dataset.hpp"

namespace colrio::imu {

using Matrix9d = Eigen::Matrix<double, 9, 9>;
using Vector9d = Eigen::Matrix<double, 9, 1>;

/// Continuous-time noise densities (the units of io::ImuInfo).
struct ImuNoise {
  double gyro_noise_density = 5.2e-4;    ///< rad/s/sqrt(Hz)
  double accel_noise_density = 5.9e-4;   ///< m/s^2/sqrt(Hz)
  double gyro_bias_random_walk = 1e-5;   ///< rad/s^2/sqrt(Hz)
  double accel_bias_random_walk = 1e-4;  ///< m/s^3/sqrt(Hz)

  static ImuNoise from_info(const io::ImuInfo& info) {
    return {info.gyro_noise_density, info.accel_noise_density, info.gyro_bias_random_walk,
            info.accel_bias_random_walk};
  }
};

struct PreintegrationConfig {
  ImuNoise noise;
  double gravity = 9.80;  ///< m/s^2, magnitude; the world is z-up
  /// Largest accepted interval between two samples, seconds. A longer one is a gap (a dropped
  /// stretch of data): add() throws ImuGapError instead of bridging it with a guess. 0.05 s is ten
  /// periods of a 200 Hz IMU.
  double max_gap = 0.05;
};

class ImuError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
/// An interval longer than PreintegrationConfig::max_gap. The preintegration is unchanged; the
/// caller decides what to do (typically: no IMU factor across the gap, restart at the new sample).
class ImuGapError : public ImuError {
 public:
  using ImuError::ImuError;
};

/// What add() did with a sample.
enum class ImuStatus {
  Started,     ///< first sample: it opens the interval, nothing integrated yet
  Integrated,  ///< the interval from the previous sample was integrated
  NonFinite,   ///< skipped: NaN or infinite time, rate or force (the next good sample bridges it)
  OutOfOrder,  ///< skipped: time not after the previous sample's (time going backwards or repeated)
};
const char* to_string(ImuStatus status);

class ImuPreintegrator {
 public:
  /// Throws std::invalid_argument for non-positive or non-finite densities, gravity or max_gap.
  explicit ImuPreintegrator(const PreintegrationConfig& config,
                            const Eigen::Vector3d& bias_g = Eigen::Vector3d::Zero(),
                            const Eigen::Vector3d& bias_a = Eigen::Vector3d::Zero());

  /// Forgets all samples and sets the linearisation bias.
  void reset(const Eigen::Vector3d& bias_g, const Eigen::Vector3d& bias_a);

  /// Adds the next sample. Skipped samples leave the state untouched and say why; an interval
  /// longer than max_gap throws ImuGapError (also leaving the state untouched).
  [[nodiscard]] ImuStatus add(const io::ImuSample& sample);

  bool started() const { return started_; }
  /// Samples integrated into the deltas (intervals), not counting the first one.
  int intervals() const { return intervals_; }
  double start_time() const { return t_start_; }
  double end_time() const { return last_.t; }
  double delta_t() const { return started_ ? last_.t - t_start_ : 0.0; }
  const io::ImuSample& last_sample() const { return last_; }
  const PreintegrationConfig& config() const { return config_; }

  const Eigen::Vector3d& bias_g() const { return bias_g_; }  ///< linearisation bias
  const Eigen::Vector3d& bias_a() const { return bias_a_; }

  // Deltas at the linearisation bias.
  const Eigen::Matrix3d& delta_R() const { return dR_; }
  const Eigen::Vector3d& delta_v() const { return dv_; }
  const Eigen::Vector3d& delta_p() const { return dp_; }
  /// Deltas corrected to first order for another bias.
  Eigen::Matrix3d delta_R(const Eigen::Vector3d& bias_g) const;
  Eigen::Vector3d delta_v(const Eigen::Vector3d& bias_g, const Eigen::Vector3d& bias_a) const;
  Eigen::Vector3d delta_p(const Eigen::Vector3d& bias_g, const Eigen::Vector3d& bias_a) const;

  // Bias Jacobians of the deltas (rotation as a right tangent perturbation).
  const Eigen::Matrix3d& dR_dbg() const { return dR_dbg_; }
  const Eigen::Matrix3d& dv_dbg() const { return dv_dbg_; }
  const Eigen::Matrix3d& dv_dba() const { return dv_dba_; }
  const Eigen::Matrix3d& dp_dbg() const { return dp_dbg_; }
  const Eigen::Matrix3d& dp_dba() const { return dp_dba_; }

  /// Covariance of (dR, dv, dp) from the white measurement noise.
  const Matrix9d& covariance() const { return covariance_; }
  /// Covariance of (bias_g_j - bias_g_i, bias_a_j - bias_a_i) from the random walk over delta_t().
  Eigen::Matrix<double, 6, 6> bias_random_walk_covariance() const;

  /// The state at end_time() from the state at start_time(), using state_i's bias (corrected to
  /// first order from the linearisation bias). The biases are carried over unchanged.
  ImuState predict(const ImuState& state_i) const;

 private:
  PreintegrationConfig config_;
  Eigen::Vector3d bias_g_, bias_a_;
  bool started_ = false;
  int intervals_ = 0;
  double t_start_ = 0.0;
  io::ImuSample last_;
  Eigen::Matrix3d dR_;
  Eigen::Vector3d dv_, dp_;
  Eigen::Matrix3d dR_dbg_, dv_dbg_, dv_dba_, dp_dbg_, dp_dba_;
  Matrix9d covariance_;
};

/// The sample at time t on the straight line between a and b (a.t <= t <= b.t): used to split
/// the samples exactly at a keyframe or sweep time.
io::ImuSample interpolate(const io::ImuSample& a, const io::ImuSample& b, double t);

}  // namespace colrio::imu
