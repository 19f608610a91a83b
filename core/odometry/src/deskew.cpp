#include "colrio/odometry/deskew.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace colrio::odometry {

DeskewStats deskew(const io::LidarFrame& frame, const ImuPoseTrack& track, const Eigen::Isometry3d& body_T_lidar,
                   const DeskewConfig& config, geometry::PointCloud& out) {
  const geometry::PointCloud& in = frame.cloud;
  if (!in.consistent()) throw std::invalid_argument("deskew: point cloud channels have different sizes");
  if (!in.empty() && !in.has_time()) throw std::invalid_argument("deskew: point cloud has no per-point time");
  const double tol = 1e-9;
  if (track.begin() > frame.stamp + tol || track.end() < frame.end_time() - tol) {
    std::ostringstream msg;
    msg << "deskew: IMU track [" << track.begin() << ", " << track.end() << "] does not cover the sweep ["
        << frame.stamp << ", " << frame.end_time() << "]";
    throw std::invalid_argument(msg.str());
  }
  // lidar_end_T_world: every point goes world-ward with its own firing pose, back with this one.
  const Eigen::Isometry3d end_T_world = (track.pose(frame.end_time()) * body_T_lidar).inverse();

  DeskewStats stats;
  stats.input = in.size();
  out.clear();
  out.reserve(in.size(), in.has_intensity(), false, in.has_ring());
  const double min2 = config.min_range * config.min_range, max2 = config.max_range * config.max_range;
  for (std::size_t i = 0; i < in.size(); ++i) {
    const Eigen::Vector3d x = in.xyz[i].cast<double>();
    const double dt = in.time[i];
    if (!x.allFinite() || !std::isfinite(dt)) {
      ++stats.non_finite;
      continue;
    }
    const double r2 = x.squaredNorm();
    if (r2 < min2 || r2 > max2) {
      ++stats.out_of_range;
      continue;
    }
    if (dt < -config.time_tolerance || dt > frame.duration + config.time_tolerance) {
      ++stats.outside_sweep;
      continue;
    }
    const double t = std::clamp(frame.stamp + dt, frame.stamp, frame.end_time());
    const Eigen::Vector3d x_end = end_T_world * (track.pose(t) * (body_T_lidar * x));
    out.xyz.push_back(x_end.cast<float>());
    if (in.has_intensity()) out.intensity.push_back(in.intensity[i]);
    if (in.has_ring()) out.ring.push_back(in.ring[i]);
  }
  stats.kept = out.size();
  return stats;
}

}  // namespace colrio::odometry
