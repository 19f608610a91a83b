#pragma once
// Motion compensation of a LiDAR sweep: every point is moved from the sensor pose at its own
// firing time to the sensor pose at the end of the sweep (the keyframe time), with body poses from
// the IMU (ImuPoseTrack). Points outside the range limits, without a finite position or with a
// firing time outside the sweep are dropped and counted.
#include <cstddef>

#include <Eigen/Geometry>

#include "colrio/geometry/point_cloud.hpp"
#include "colrio/io/dataset.hpp"
#include "colrio/odometry/imu_pose_track.hpp"

namespace colrio::odometry {

struct DeskewConfig {
  double min_range = 0.5;    ///< metres from the sensor; closer returns are the robot itself
  double max_range = 100.0;  ///< metres
  /// Seconds a firing time may lie outside [0, duration] (time quantisation) before the point is
  /// dropped rather than extrapolated.
  double time_tolerance = 1e-4;
};

struct DeskewStats {
  std::size_t input = 0, kept = 0;
  std::size_t out_of_range = 0, non_finite = 0, outside_sweep = 0;
};

/// Writes into `out` the points of `frame` (LiDAR frame, per-point time since frame.stamp) in the
/// LiDAR frame at frame.end_time(). `track` must cover [frame.stamp, frame.end_time()]. Intensity
/// and ring are carried over; `out` has no time channel (every point is now at the sweep end).
/// Throws std::invalid_argument if the cloud has no time channel, inconsistent channels, or the
/// track does not cover the sweep.
DeskewStats deskew(const io::LidarFrame& frame, const ImuPoseTrack& track, const Eigen::Isometry3d& body_T_lidar,
                   const DeskewConfig& config, geometry::PointCloud& out);

}  // namespace colrio::odometry
