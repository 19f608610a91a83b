#pragma once
// Every accepted keyframe, per robot and session, in index order. The store enforces the order:
// within a session indices start anywhere and must increase; a repeated index is a duplicate.
#include <cstdint>
#include <map>
#include <optional>
#include <vector>

#include <Eigen/Geometry>

#include <colrio/msgs/Keyframe.h>

#include "validation.hpp"

namespace colrio::server {

struct StoredKeyframe {
  std::uint32_t index = 0;
  double stamp = 0.0;
  Eigen::Isometry3d odom_T_body = Eigen::Isometry3d::Identity();
  msgs::Keyframe message;  ///< as received (cloud blob and descriptor still coded)
};

struct RobotSession {
  std::uint32_t session_id = 0;
  std::vector<StoredKeyframe> keyframes;
};

class KeyframeStore {
 public:
  /// Adds a validated keyframe, or says why it cannot be added (duplicate, out of order).
  std::optional<Problem> insert(const msgs::Keyframe& keyframe);

  /// Sessions of a robot in the order they first appeared (empty when the robot is unknown).
  const std::vector<RobotSession>& sessions(std::uint16_t robot_id) const;
  std::vector<std::uint16_t> robots() const;
  std::size_t keyframe_count(std::uint16_t robot_id) const;
  std::size_t total_keyframes() const { return total_; }

 private:
  std::map<std::uint16_t, std::vector<RobotSession>> robots_;
  std::size_t total_ = 0;
};

}  // namespace colrio::server
