#include "mission_recording.hpp"

#include <algorithm>
#include <cmath>

#include <colrio/bag/mcap_writer.hpp>
#include <colrio/bag/ros2_definitions.hpp>

namespace colrio::server {

MissionRecording::MissionRecording(const std::string& path) : path_(path) {
  bag::McapWriterOptions options;
  options.overwrite = true;  // like every other output of the run's directory
  writer_ = std::make_unique<bag::McapWriter>(path, options);
}

MissionRecording::~MissionRecording() = default;

std::uint16_t MissionRecording::channel(const ViewMessage& m) {
  const auto known = channels_.find(m.topic);
  if (known != channels_.end()) return known->second;
  auto schema = schemas_.find(m.type);
  if (schema == schemas_.end())
    schema = schemas_.emplace(m.type, writer_->add_schema(m.type, "ros2msg", bag::ros2msg_definition(m.type))).first;
  return channels_[m.topic] = writer_->add_channel(schema->second, m.topic, "cdr");
}

void MissionRecording::record(const std::vector<ViewMessage>& messages, double stamp) {
  const auto ns = static_cast<std::uint64_t>(std::llround(std::max(stamp, 0.0) * 1e9));
  for (const ViewMessage& m : messages) {
    writer_->write(channel(m), ns, ns, m.cdr.data(), m.cdr.size());
    ++messages_;
  }
}

void MissionRecording::close() { writer_->close(); }

}  // namespace colrio::server
