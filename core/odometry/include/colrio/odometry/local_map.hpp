#pragma once
// The scan-to-map target of the odometry: the clouds of the most recent keyframes and of older
// keyframes near the newest one, each placed with its current (smoothed) pose and merged on a
// voxel grid. Rebuilt when a keyframe is added, so the map follows the smoother's refinements
// instead of freezing the first estimate of every point. Each keyframe's points get their GICP
// covariances once, when it is added, from their neighbours in the map they join; a rebuild only
// rotates them (R C R^T) and keeps the newest keyframe's point in each voxel, so it costs a
// transform and a hash, not a nearest-neighbour search over the whole map. Every keyframe of the
// mission is kept (a revisit registers against it): in memory while rebuilds merge it, on disk
// after (resident_rebuilds). Each point is kept small: its plane normal is its whole covariance
// under the plane regularisation (registration/covariance.hpp), 12 bytes, not a 72-byte matrix.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <map>
#include <memory>
#include <optional>
#include <unordered_set>

#include <Eigen/Geometry>

#include "colrio/geometry/point_cloud.hpp"
#include "colrio/lidar/voxel_grid.hpp"
#include "colrio/registration/gicp.hpp"

namespace colrio::odometry {

struct LocalMapConfig {
  /// Map resolution, metres: coarser than the scan, since a map point only has to carry a plane.
  double voxel_size = 0.4;
  /// The newest keyframes, always in the map: they overlap the current scan the most.
  std::size_t recent_keyframes = 10;
  /// Older keyframes within this distance (metres) of the newest are added too, so revisiting a
  /// street registers against what was seen there, not only against the last few metres.
  double radius = 25.0;
  /// Upper bound on the keyframes merged, nearest first after the recent ones (bounds the cost).
  std::size_t max_keyframes = 30;
  /// Neighbours for a new map point's covariance (the map is denser than a scan: 20 span ~1 m).
  int covariance_neighbours = 20;
  /// Keyframes no rebuild has merged for this many rebuilds (one per keyframe: about as many
  /// metres driven) move to an unlinked temporary file and come back when a rebuild selects them
  /// again, on a revisit: memory holds the map around the robot, not the whole mission (a campus
  /// keyframe holds about 175 kB of points and normals). A rebuild merges the recent keyframes and
  /// old ones along the street, so on a path driven again and again each lap brings back a
  /// corridor of old keyframes: with 100, one robot driving its campus loop 3.5 times (1539
  /// keyframes) grew its heap by 39 kB per keyframe, with 15 by 3.6 kB, at the same ATE and frame
  /// time (`colrio_bench odometry --resident-rebuilds N`, docs/BENCHMARKS.md). 0: every keyframe
  /// stays in memory.
  std::size_t resident_rebuilds = 15;
};

class LocalMap {
 public:
  explicit LocalMap(const LocalMapConfig& config = {});

  /// A keyframe's cloud in its LiDAR frame and its world_T_lidar. The cloud is downsampled to the
  /// map resolution and given covariances (with `gicp`'s neighbour count and threads) before it is
  /// stored. Throws std::invalid_argument if the id exists.
  void add_keyframe(std::uint64_t id, const geometry::PointCloud& cloud, const Eigen::Isometry3d& world_T_lidar,
                    registration::Gicp& gicp);
  /// New pose estimate of a stored keyframe; unknown ids are ignored (false).
  bool update_pose(std::uint64_t id, const Eigen::Isometry3d& world_T_lidar);
  /// world_T_lidar of a stored keyframe; nullopt for an unknown id.
  std::optional<Eigen::Isometry3d> pose(std::uint64_t id) const;
  /// Moves the keyframes from `first` on: world_T_lidar becomes shift * world_T_lidar (a
  /// correction of the odometry's frame from there). Returns how many moved; rebuild() follows.
  std::size_t move_keyframes(std::uint64_t first, const Eigen::Isometry3d& shift);

  /// Merges the selected keyframes around keyframe `newest` into the target.
  void rebuild(std::uint64_t newest);

  const registration::KdTreeTarget& target() const { return target_; }
  /// The keyframe each target point comes from (parallel to target().cloud().points).
  const std::vector<std::uint64_t>& target_keyframes() const { return target_keyframes_; }
  std::size_t keyframes() const { return keyframes_.size(); }
  /// Keyframes merged by the last rebuild.
  std::size_t merged() const { return merged_; }
  /// The oldest keyframe of the trail the last rebuild merged: the unbroken run of ids that ends at
  /// its newest keyframe (a revisit's older keyframes are not part of it).
  std::uint64_t trail_start() const { return trail_start_; }
  /// Keyframes whose points are on disk now, and how many times one was read back.
  std::size_t on_disk() const { return on_disk_; }
  std::size_t reloaded() const { return reloaded_; }

 private:
  struct Keyframe {
    // LiDAR frame, map resolution. A point's covariance is I - (1 - kPlaneEpsilon) n n^T for its
    // unit normal n, or the identity (too few neighbours for a plane) where n is zero.
    std::vector<Eigen::Vector3f> points, normals;
    std::vector<float> intensity;  // normalised; empty if absent
    Eigen::Isometry3d world_T_lidar;
    std::uint64_t last_merged = 0;  // the rebuild that last merged it
    // On disk (the points never change, only the pose): where, and what, once written.
    bool written = false, resident = true, with_intensity = false;
    long offset = 0;
    std::size_t count = 0;
  };
  /// Frees a keyframe's points once they are on disk; a disk that refuses keeps them in memory.
  void move_to_disk(Keyframe& keyframe);
  /// Reads them back; throws std::runtime_error if the file fails.
  void bring_back(std::uint64_t id, Keyframe& keyframe);
  LocalMapConfig config_;
  lidar::VoxelGrid grid_;
  std::map<std::uint64_t, Keyframe> keyframes_;
  geometry::PointCloud downsampled_;
  std::vector<Eigen::Vector3f> support_;  // map plus new points, for the new points' covariances
  std::vector<Eigen::Matrix3d> covariances_;  // the new points', before they become normals
  registration::KdTree support_tree_;
  registration::KdTreeTarget target_;
  std::vector<std::uint64_t> target_keyframes_;
  std::vector<float> scratch_;
  std::size_t merged_ = 0;
  std::uint64_t trail_start_ = 0;
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> disk_{nullptr, &std::fclose};
  bool disk_failed_ = false;
  std::uint64_t rebuilds_ = 0;
  std::size_t on_disk_ = 0, reloaded_ = 0;
};

}  // namespace colrio::odometry
