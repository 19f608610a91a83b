#include "keyframe_ledger.hpp"

#include <string>

namespace colrio::server {

std::optional<Problem> KeyframeLedger::insert(const msgs::Keyframe& kf) {
  auto& sessions = robots_[kf.robot_id()];
  SessionKeyframes* session = nullptr;
  for (auto& s : sessions)
    if (s.session_id == kf.session_id()) session = &s;
  if (!session) {
    sessions.push_back(SessionKeyframes{kf.session_id(), 0, 0});
    session = &sessions.back();
  }
  if (session->count > 0) {
    if (kf.index() == session->last_index)
      return Problem{Rejection::kDuplicate, "index " + std::to_string(kf.index()) + " already received"};
    if (kf.index() < session->last_index)
      return Problem{Rejection::kOutOfOrder,
                     "index " + std::to_string(kf.index()) + " after " + std::to_string(session->last_index)};
  }
  session->last_index = kf.index();
  ++session->count;
  ++total_;
  return std::nullopt;
}

const std::vector<SessionKeyframes>& KeyframeLedger::sessions(std::uint16_t robot_id) const {
  static const std::vector<SessionKeyframes> none;
  const auto it = robots_.find(robot_id);
  return it == robots_.end() ? none : it->second;
}

std::vector<std::uint16_t> KeyframeLedger::robots() const {
  std::vector<std::uint16_t> ids;
  for (const auto& [id, sessions] : robots_) ids.push_back(id);
  return ids;
}

std::size_t KeyframeLedger::keyframe_count(std::uint16_t robot_id) const {
  std::size_t n = 0;
  for (const auto& s : sessions(robot_id)) n += s.count;
  return n;
}

}  // namespace colrio::server
