#include "view_outputs.hpp"

#include <spdlog/spdlog.h>

namespace colrio::server {

ViewOutputs::ViewOutputs(ViewSettings settings, std::unique_ptr<Ros2View> live, const std::string& record_path)
    : view_(settings), live_(std::move(live)), record_path_(record_path) {
  if (!record_path.empty()) recording_ = std::make_unique<MissionRecording>(record_path);
}

ViewOutputs::~ViewOutputs() = default;

void ViewOutputs::after_update(const backend::SwarmMapper& mapper, double stamp, bool final) {
  if (!live_ && !recording_) return;
  std::vector<ViewMessage> messages = view_.after_update(mapper, stamp, recording_ || live_->map_wanted(), final);
  if (live_) {
    const std::size_t refused = live_->publish(messages);
    published_ += messages.size() - refused;
    refused_ += refused;
  }
  if (recording_) record(messages, stamp, final);
}

void ViewOutputs::record(const std::vector<ViewMessage>& messages, double stamp, bool final) {
  try {
    recording_->record(messages, stamp);
    recorded_ = recording_->messages();
    if (final) {
      recording_->close();
      spdlog::info("recording '{}': {} messages", record_path_, recorded_);
      recording_.reset();
    }
  } catch (const std::exception& e) {
    record_error_ = e.what();
    spdlog::error("recording '{}' stopped after {} messages: {}", record_path_, recorded_, record_error_);
    try {
      recording_->close();
    } catch (const std::exception&) {
      // what was written before stays readable chunk by chunk (mission_recording.hpp)
    }
    recording_.reset();
  }
}

nlohmann::json ViewOutputs::summary() const {
  nlohmann::json j = {{"published", published_}, {"refused", refused_}, {"recorded", recorded_}};
  j["recording"] = record_path_.empty() ? nlohmann::json(nullptr) : nlohmann::json(record_path_);
  j["recording_error"] = record_error_.empty() ? nlohmann::json(nullptr) : nlohmann::json(record_error_);
  return j;
}

}  // namespace colrio::server
