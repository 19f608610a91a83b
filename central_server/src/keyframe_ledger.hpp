#pragma once
// Which keyframes and clouds arrived, per robot and session: the ledger enforces their order
// (within a session indices start anywhere and must increase; a repeated index is a duplicate),
// pairs each cloud with its keyframe's pose part, and counts them. It keeps no keyframe: the
// mapper holds each cloud once, and the journal on disk is what a restarted server replays.
#include <cstdint>
#include <map>
#include <optional>
#include <set>
#include <vector>

#include <colrio/msgs/Keyframe.h>

#include "validation.hpp"

namespace colrio::server {

struct SessionKeyframes {
  std::uint32_t session_id = 0;
  std::size_t count = 0;
  std::uint32_t last_index = 0;  ///< valid when count > 0
  std::size_t clouds = 0;         ///< clouds taken
  std::size_t clouds_received = 0;  ///< clouds that came, taken or refused (what the link delivered)
  std::uint32_t next_cloud_index = 0;  ///< one past the newest cloud received; 0: none
  /// Announced clouds (Keyframe::cloud_follows) that a later cloud passed: the robot dropped them.
  std::size_t clouds_missing = 0;
  std::set<std::uint32_t> awaiting;  ///< keyframes taken whose announced cloud has not come yet
};

class KeyframeLedger {
 public:
  /// Enters a validated keyframe's pose part, or says why it cannot be entered (duplicate, out of order).
  std::optional<Problem> insert(const msgs::Keyframe& keyframe);
  /// Why insert would refuse the keyframe now, if it would.
  std::optional<Problem> check(const msgs::Keyframe& keyframe) const;

  /// A cloud came from its robot's writer (whether or not it is then taken): the receipt counts it.
  void received(const msgs::KeyframeCloud& cloud);
  /// Whether the cloud's keyframe has had its turn: its pose part was taken, or a later one was.
  /// Before that the cloud came early (it overtook its pose part) and waits for it.
  bool keyframe_passed(const msgs::KeyframeCloud& cloud) const;
  /// Pairs a validated cloud whose keyframe has passed with it; or says why not: a repeated or
  /// older cloud, or one whose keyframe was refused or announced no cloud. Announced clouds it
  /// passes are counted as missing.
  std::optional<Problem> insert(const msgs::KeyframeCloud& cloud);

  /// Sessions of a robot in the order they first appeared (empty when the robot is unknown).
  const std::vector<SessionKeyframes>& sessions(std::uint16_t robot_id) const;
  const SessionKeyframes* session(std::uint16_t robot_id, std::uint32_t session_id) const;
  std::vector<std::uint16_t> robots() const;
  std::size_t keyframe_count(std::uint16_t robot_id) const;
  std::size_t total_keyframes() const { return total_; }
  std::size_t total_clouds() const { return clouds_; }

 private:
  SessionKeyframes& open(std::uint16_t robot_id, std::uint32_t session_id);

  std::map<std::uint16_t, std::vector<SessionKeyframes>> robots_;
  std::size_t total_ = 0, clouds_ = 0;
};

}  // namespace colrio::server
