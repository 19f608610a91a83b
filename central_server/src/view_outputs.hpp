#pragma once
// Where the swarm view goes after each update: the live ROS 2 topics (ros2_view.hpp), when the
// server publishes them, and the MCAP recording (mission_recording.hpp), when one was asked for.
// A recording that fails (a full disk) is closed as far as it can be, logged once and dropped:
// the mission goes on.
#include <cstdint>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "mission_recording.hpp"
#include "ros2_view.hpp"
#include "swarm_view.hpp"

namespace colrio::server {

class ViewOutputs {
 public:
  /// `live` may be null (a replay, or the server with DDS-Security); `record_path` empty: none.
  /// Throws bag::BagError when the recording cannot be created.
  ViewOutputs(ViewSettings settings, std::unique_ptr<Ros2View> live, const std::string& record_path);
  ~ViewOutputs();

  /// After an update at source time `stamp`; `final` after the last solve (then the map is always
  /// made and the recording closed).
  void after_update(const backend::SwarmMapper& mapper, double stamp, bool final = false);

  /// summary.json's "view": topics published, messages recorded, the recording's path and error.
  nlohmann::json summary() const;

 private:
  void record(const std::vector<ViewMessage>& messages, double stamp, bool final);

  SwarmView view_;
  std::unique_ptr<Ros2View> live_;
  std::unique_ptr<MissionRecording> recording_;
  std::string record_path_, record_error_;
  std::uint64_t recorded_ = 0, published_ = 0, refused_ = 0;
};

}  // namespace colrio::server
