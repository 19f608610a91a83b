#pragma once
// Body poses over a short span (one LiDAR sweep) propagated from a state with the IMU samples,
// bias-corrected with the state's biases, and interpolated in between samples.
#include <vector>

#include <Eigen/Geometry>

#include "colrio/imu/imu_state.hpp"
#include "colrio/imu/preintegration.hpp"
#include "colrio/io/dataset.hpp"

namespace colrio::odometry {

class ImuPoseTrack {
 public:
  /// Propagates `start` (at start.t) through `samples` up to `end_time`. The samples must be in
  /// time order and bracket [start.t, end_time]: one at or before start.t and one at or after
  /// end_time. Non-finite and out-of-order samples are skipped (skipped() counts them); a gap
  /// longer than config.max_gap throws imu::ImuGapError, missing coverage throws imu::ImuError.
  ImuPoseTrack(const imu::ImuState& start, const std::vector<io::ImuSample>& samples, double end_time,
               const imu::PreintegrationConfig& config);

  double begin() const { return times_.front(); }
  double end() const { return times_.back(); }
  int skipped() const { return skipped_; }
  /// world_T_body at t in [begin(), end()]: geodesic (SLERP) rotation and linear translation
  /// between the two nodes around t, weight (t - t_k) / (t_k+1 - t_k) on node k+1.
  Eigen::Isometry3d pose(double t) const;
  /// The propagated state at end().
  const imu::ImuState& end_state() const { return end_state_; }

 private:
  std::vector<double> times_;
  std::vector<Eigen::Quaterniond> rotations_;
  std::vector<Eigen::Vector3d> positions_;
  imu::ImuState end_state_;
  int skipped_ = 0;
};

}  // namespace colrio::odometry
