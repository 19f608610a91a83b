#pragma once
// Every robot session's keyframes as the back end holds them: their keys, the odometry and clouds
// the robot sent, its body poses by time (keyframes and the poses its ranges carry) and their
// interpolation, and the per-trajectory state of the alignment and the noise calibration.
//
// Keys: trajectory t (a robot session; a robot that restarts gets a new one) and keyframe index i
// pack into t << 32 | i.
#include <array>
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "colrio/backend/mapper_inputs.hpp"
#include "colrio/backend/pose_graph.hpp"
#include "colrio/geometry/point_cloud.hpp"

namespace colrio::backend {

inline Key make_key(std::size_t trajectory, std::uint32_t index) {
  return (static_cast<Key>(trajectory) << 32) | index;
}
inline std::size_t trajectory_of_key(Key key) { return static_cast<std::size_t>(key >> 32); }
inline std::uint32_t index_of_key(Key key) { return static_cast<std::uint32_t>(key & 0xffffffffu); }

/// A frame guess (x, y, z, yaw) with its covariance.
using PlanarFrame = std::pair<Eigen::Vector4d, Eigen::Matrix4d>;

struct Trajectory {
  std::size_t id = 0;
  std::uint16_t robot = 0;
  std::uint32_t session = 0;
  bool aligned = false;          ///< in the world frame (else in its own odometry frame)
  bool joined_this_update = false;  ///< aligned in the update under way: not yet solved with its factors
  /// Aligned trajectories whose heights relative to each other were measured share a group
  /// (height_levelling.hpp); its id is one of its trajectories'.
  std::size_t height_group = 0;
  std::vector<std::uint32_t> indices;
  std::vector<double> stamps;
  std::vector<Eigen::Isometry3d> odom;  ///< odom_T_body as the robot sent it
  std::vector<double> travelled;        ///< metres along the odometry up to each keyframe
  /// Each keyframe's cloud as coded (MapperKeyframe::coded_cloud), empty until it comes; cloud()
  /// decodes one.
  std::vector<std::vector<std::uint8_t>> coded_clouds;
  std::optional<std::size_t> newest_cloud;  ///< position of the last keyframe that received its cloud
  /// The body's height above the ground under it at one keyframe, from the first cloud the
  /// trajectory received: keyframe 0's may come late or never.
  struct GroundHeight {
    std::size_t position = 0;
    double metres = 0.0;
  };
  std::optional<GroundHeight> height_above_ground;
  std::map<std::uint32_t, std::size_t> position;  ///< index -> position in the vectors above
  /// A body pose at one time: a keyframe (no offset), or the body when this robot measured a
  /// range, as an offset from a keyframe. Ten drones ranging each other bring about 75 of these
  /// per keyframe, so a sample is kept in 40 bytes: the offset in single precision, since it
  /// spans one keyframe's motion (metres), which a float resolves to well under a micrometre and
  /// a microradian.
  struct Sample {
    Sample(double stamp, std::size_t position, const Eigen::Isometry3d& keyframe_T_body);
    Eigen::Isometry3d keyframe_T_body() const;
    double stamp = 0.0;
    std::uint32_t position = 0;
    std::array<float, 4> rotation{};     ///< keyframe_R_body as a quaternion (x, y, z, w)
    std::array<float, 3> translation{};  ///< keyframe_t_body
  };
  std::vector<Sample> samples;  ///< ascending stamps, one sample per stamp
  /// Puts a sample in time order. At a stamp already sampled, the keyframe's own sample
  /// (`replace`) takes the place; a range's is dropped (the body was already known there).
  void add_sample(const Sample& sample, bool replace);

  // Noise calibration (noise_calibration.hpp).
  std::vector<FactorId> odometry_factors;
  double odometry_information_scale = 1.0;  ///< product of its re-estimates so far

  // Alignment (frame_alignment.hpp), while not aligned.
  std::size_t ranges_at_last_range_alignment = 0;  ///< 0: never tried
  std::optional<std::size_t> guided_retry_at;      ///< keyframes at which range-guided loops are worth another try
  std::optional<PlanarFrame> guided_last;          ///< the last consistent but ill-conditioned guided frame

  /// Loop spacing (SwarmMapperConfig::loop_spacing): candidate trajectory id -> the query index of
  /// the last loop accepted with it.
  std::map<std::size_t, std::uint32_t> last_loop_query;

  /// A new keyframe after the last (the caller checks the order): its odometry, its place along
  /// the path and its pose sample; no cloud yet (add_cloud).
  void append(std::uint32_t index, double stamp, const Eigen::Isometry3d& odom_T_body);
  /// The cloud of the keyframe at position i, which has none yet and is after newest_cloud (the
  /// caller checks both): `cloud` decoded and `coded` as kept; the first one also gives the
  /// height above ground.
  void add_cloud(std::size_t i, const geometry::PointCloud& cloud, std::vector<std::uint8_t> coded);
  bool has_cloud(std::size_t i) const { return !coded_clouds.at(i).empty(); }
  /// The cloud of the keyframe at position i, decoded (about 0.15 ms for a robot's keyframe).
  /// Throws std::logic_error for a keyframe without its cloud.
  geometry::PointCloud cloud(std::size_t i) const;
  Key key_at(std::size_t i) const { return make_key(id, indices[i]); }
  std::size_t position_of(Key key) const { return position.at(index_of_key(key)); }
  /// Aligned before the update under way (so its poses have been solved with its factors).
  bool settled() const { return aligned && !joined_this_update; }
};

class TrajectoryBook {
 public:
  /// The trajectory of a robot session, new if unknown. The first trajectory's odometry frame is
  /// the world frame: it starts aligned.
  Trajectory& open(std::uint16_t robot, std::uint32_t session);
  Trajectory* find(std::uint16_t robot, std::uint32_t session);
  const Trajectory* find(std::uint16_t robot, std::uint32_t session) const;
  Trajectory& of(Key key) { return *trajectories_.at(trajectory_of_key(key)); }
  const Trajectory& of(Key key) const { return *trajectories_.at(trajectory_of_key(key)); }
  Trajectory& operator[](std::size_t id) { return *trajectories_.at(id); }
  const Trajectory& operator[](std::size_t id) const { return *trajectories_.at(id); }
  std::size_t size() const { return trajectories_.size(); }
  /// The robot session's keyframe key; nullopt for an unknown session or index.
  std::optional<Key> key_of(std::uint16_t robot, std::uint32_t session, std::uint32_t index) const;
  /// odom_T_body of a keyframe as its robot sent it.
  const Eigen::Isometry3d& odom_pose(Key key) const;
  /// The measuring robot's trajectory of a range, or nullptr.
  const Trajectory* measuring(const MapperRange& range) const { return find(range.robot, range.session); }
  /// The peer's newest session whose keyframes start at or before the range; nullptr if none.
  const Trajectory* peer(const MapperRange& range) const;
  /// Keeps the measuring robot's body pose at the range time; false while its keyframe has not arrived.
  bool add_sample(const MapperRange& range);

  auto begin() { return trajectories_.begin(); }
  auto end() { return trajectories_.end(); }
  auto begin() const { return trajectories_.cbegin(); }
  auto end() const { return trajectories_.cend(); }

 private:
  std::vector<std::unique_ptr<Trajectory>> trajectories_;
  std::map<std::pair<std::uint16_t, std::uint32_t>, std::size_t> ids_;
};

/// t's body pose at `stamp` from its samples: in its odometry frame, or (world) with the graph's
/// current estimate of its keyframes; nullopt outside them or where two samples are more than
/// `max_gap_s` apart (SwarmMapperConfig::max_sample_gap_s).
std::optional<Eigen::Isometry3d> body_at(const Trajectory& t, const PoseGraph& graph, double stamp, bool world,
                                         double max_gap_s);

/// Position of the keyframe nearest in time (stamps ascending, not empty).
std::size_t nearest_keyframe(const std::vector<double>& stamps, double stamp);

/// The body's height above the ground under it, from a keyframe's cloud (body frame) turned
/// upright by the odometry's gravity-aligned rotation; nullopt for fewer than 100 points.
std::optional<double> height_above_ground(const geometry::PointCloud& cloud, const Eigen::Matrix3d& odom_R_body);

}  // namespace colrio::backend
