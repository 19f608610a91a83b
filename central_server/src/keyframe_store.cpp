#include "keyframe_store.hpp"

#include <colrio/msgs/convert.hpp>

namespace colrio::server {

std::optional<Problem> KeyframeStore::insert(const msgs::Keyframe& kf) {
  auto& sessions = robots_[kf.robot_id()];
  RobotSession* session = nullptr;
  for (auto& s : sessions)
    if (s.session_id == kf.session_id()) session = &s;
  if (!session) {
    sessions.push_back(RobotSession{kf.session_id(), {}});
    session = &sessions.back();
  }
  if (!session->keyframes.empty()) {
    const std::uint32_t last = session->keyframes.back().index;
    if (kf.index() == last)
      return Problem{Rejection::kDuplicate, "index " + std::to_string(kf.index()) + " already received"};
    if (kf.index() < last)
      return Problem{Rejection::kOutOfOrder,
                     "index " + std::to_string(kf.index()) + " after " + std::to_string(last)};
  }
  session->keyframes.push_back(StoredKeyframe{kf.index(), kf.stamp(), msgs::to_eigen(kf.odom_T_body()), kf});
  ++total_;
  return std::nullopt;
}

const std::vector<RobotSession>& KeyframeStore::sessions(std::uint16_t robot_id) const {
  static const std::vector<RobotSession> none;
  const auto it = robots_.find(robot_id);
  return it == robots_.end() ? none : it->second;
}

std::vector<std::uint16_t> KeyframeStore::robots() const {
  std::vector<std::uint16_t> ids;
  for (const auto& [id, sessions] : robots_) ids.push_back(id);
  return ids;
}

std::size_t KeyframeStore::keyframe_count(std::uint16_t robot_id) const {
  std::size_t n = 0;
  for (const auto& s : sessions(robot_id)) n += s.keyframes.size();
  return n;
}

}  // namespace colrio::server
