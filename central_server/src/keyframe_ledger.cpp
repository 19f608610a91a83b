#include "keyframe_ledger.hpp"

#include <string>

namespace colrio::server {

std::optional<Problem> KeyframeLedger::check(const msgs::Keyframe& kf) const {
  const SessionKeyframes* s = session(kf.robot_id(), kf.session_id());
  if (!s || s->count == 0) return std::nullopt;
  if (kf.index() == s->last_index)
    return Problem{Rejection::kDuplicate, "index " + std::to_string(kf.index()) + " already received"};
  if (kf.index() < s->last_index)
    return Problem{Rejection::kOutOfOrder, "index " + std::to_string(kf.index()) + " after " + std::to_string(s->last_index)};
  return std::nullopt;
}

std::optional<Problem> KeyframeLedger::insert(const msgs::Keyframe& kf) {
  if (auto problem = check(kf)) return problem;
  SessionKeyframes& s = open(kf.robot_id(), kf.session_id());
  s.last_index = kf.index();
  ++s.count;
  ++total_;
  if (kf.cloud_follows()) s.awaiting.insert(kf.index());
  return std::nullopt;
}

void KeyframeLedger::received(const msgs::KeyframeCloud& kc) {
  SessionKeyframes& s = open(kc.robot_id(), kc.session_id());
  ++s.clouds_received;
  if (kc.index() >= s.next_cloud_index) s.next_cloud_index = kc.index() + 1;
}

bool KeyframeLedger::keyframe_passed(const msgs::KeyframeCloud& kc) const {
  const SessionKeyframes* s = session(kc.robot_id(), kc.session_id());
  return s && s->count > 0 && kc.index() <= s->last_index;
}

std::optional<Problem> KeyframeLedger::insert(const msgs::KeyframeCloud& kc) {
  SessionKeyframes& s = open(kc.robot_id(), kc.session_id());
  const auto it = s.awaiting.find(kc.index());
  if (it == s.awaiting.end()) {
    return Problem{kc.index() <= s.last_index && s.count > 0 ? Rejection::kNoKeyframe : Rejection::kOutOfOrder,
                   "cloud " + std::to_string(kc.index()) +
                       (s.count > 0 && kc.index() <= s.last_index
                            ? ": its keyframe was refused, announced no cloud, or has its cloud already"
                            : ": its keyframe has not come")};
  }
  // One writer delivers a robot's clouds in index order: the announced ones before this never come.
  for (auto older = s.awaiting.begin(); older != it;) {
    older = s.awaiting.erase(older);
    ++s.clouds_missing;
  }
  s.awaiting.erase(it);
  ++s.clouds;
  ++clouds_;
  return std::nullopt;
}

SessionKeyframes& KeyframeLedger::open(std::uint16_t robot_id, std::uint32_t session_id) {
  auto& sessions = robots_[robot_id];
  for (auto& s : sessions)
    if (s.session_id == session_id) return s;
  sessions.push_back(SessionKeyframes{});
  sessions.back().session_id = session_id;
  return sessions.back();
}

const SessionKeyframes* KeyframeLedger::session(std::uint16_t robot_id, std::uint32_t session_id) const {
  for (const auto& s : sessions(robot_id))
    if (s.session_id == session_id) return &s;
  return nullptr;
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
