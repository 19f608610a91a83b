#pragma once
// Ties each UWB range to this robot's odometry as the server needs it (DESIGN.md section 4): the
// latest keyframe at or before the range, and the odometry offset keyframe_T_body from that
// keyframe to the body at the range's time, interpolated between the two odometry poses that
// bracket it. A range waits until a pose after it exists; ranges before the first keyframe have
// nothing to hang on and are counted, not sent.
#include <cstddef>
#include <cstdint>
#include <deque>
#include <vector>

#include <Eigen/Geometry>

#include <colrio/io/dataset.hpp>

namespace colrio::robot {

struct TaggedRange {
  io::UwbRange range;
  std::uint32_t keyframe_index = 0;
  Eigen::Isometry3d keyframe_T_body = Eigen::Isometry3d::Identity();
};

class RangeTagger {
 public:
  /// Non-finite or negative ranges are counted and dropped.
  void add_range(const io::UwbRange& range);
  /// The odometry pose at time t (in time order); `keyframe_index` if this pose is a keyframe.
  /// Resolves the waiting ranges up to t into `out`.
  void add_pose(double t, const Eigen::Isometry3d& odom_T_body, const std::uint32_t* keyframe_index,
                std::vector<TaggedRange>& out);

  std::size_t waiting() const { return waiting_.size(); }
  std::size_t dropped_invalid() const { return dropped_invalid_; }
  std::size_t dropped_before_keyframe() const { return dropped_before_keyframe_; }

 private:
  std::deque<io::UwbRange> waiting_;
  bool has_pose_ = false, has_keyframe_ = false;
  double last_t_ = 0.0;
  Eigen::Isometry3d last_pose_ = Eigen::Isometry3d::Identity();
  std::uint32_t keyframe_index_ = 0;
  Eigen::Isometry3d keyframe_pose_ = Eigen::Isometry3d::Identity();
  std::size_t dropped_invalid_ = 0, dropped_before_keyframe_ = 0;
};

}  // namespace colrio::robot
