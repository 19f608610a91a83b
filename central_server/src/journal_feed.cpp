#include "journal_feed.hpp"

#include <optional>

#include <spdlog/spdlog.h>

#include "message_to_mapper.hpp"
#include "validation.hpp"

namespace colrio::server {

bool feed_journal_record(const JournalReader& reader, const JournalRecord& r, BackendFeed& feed) {
  if (r.type == RecordType::kUpdate) {
    feed.update();
    return true;
  }
  if (r.type != RecordType::kKeyframe && r.type != RecordType::kRangeBatch) return true;
  const auto& limits = reader.settings().limits;
  std::optional<Problem> problem;
  if (r.type == RecordType::kKeyframe) {
    const msgs::Keyframe kf = reader.keyframe(r);
    geometry::PointCloud cloud;
    problem = validate(kf, limits, &cloud);
    if (!problem) feed.add_keyframe(to_mapper_keyframe(kf, std::move(cloud)));
  } else {
    const msgs::RangeBatch batch = reader.range_batch(r);
    problem = validate(batch, limits);
    if (!problem) feed.add_ranges(batch.robot_id(), to_mapper_ranges(batch));
  }
  if (problem)
    spdlog::warn("journal '{}': record {} at offset {}: this build rejects the {} ({}: {}); skipped, so the back end "
                 "differs from the server that wrote it", reader.path(), r.number, r.offset, to_string(r.type),
                 to_string(problem->reason), problem->detail);
  return !problem;
}

void log_journal_progress(const char* what, const JournalReader& reader, const JournalRecord& r, const FedInput& fed,
                          int& next_tenth) {
  const int tenth = reader.size() ? static_cast<int>(10 * reader.offset() / reader.size()) : 10;
  if (tenth < next_tenth) return;
  next_tenth = tenth + 1;
  spdlog::info("{}: {} % ({} of {} bytes): {} records, {} keyframes, {} range batches, {} updates", what, 10 * tenth,
               reader.offset(), reader.size(), r.number, fed.keyframes, fed.range_batches, fed.updates);
}

}  // namespace colrio::server
