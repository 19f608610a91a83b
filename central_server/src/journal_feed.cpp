#include "journal_feed.hpp"

#include <spdlog/spdlog.h>

#include "message_to_mapper.hpp"
#include "validation.hpp"

namespace colrio::server {

namespace {

void warn_skipped(const JournalReader& reader, const JournalRecord& r, const Problem& problem) {
  spdlog::warn("journal '{}': record {} at offset {}: this build rejects the {} ({}: {}); skipped, so the back end "
               "differs from the server that wrote it", reader.path(), r.number, r.offset, to_string(r.type),
               to_string(problem.reason), problem.detail);
}

}  // namespace

bool feed_keyframe(const JournalReader& reader, const JournalRecord& r, const msgs::Keyframe& kf, BackendFeed& feed) {
  if (const auto problem = validate(kf, reader.settings().limits)) {
    warn_skipped(reader, r, *problem);
    return false;
  }
  feed.add_keyframe(to_mapper_keyframe(kf));
  return true;
}

bool feed_cloud(const JournalReader& reader, const JournalRecord& r, const msgs::KeyframeCloud& kc, BackendFeed& feed) {
  geometry::PointCloud cloud;
  if (const auto problem = validate(kc, reader.settings().limits, &cloud)) {
    warn_skipped(reader, r, *problem);
    return false;
  }
  feed.add_cloud(to_mapper_cloud(kc, std::move(cloud)));
  return true;
}

bool feed_range_batch(const JournalReader& reader, const JournalRecord& r, const msgs::RangeBatch& batch,
                      BackendFeed& feed) {
  if (const auto problem = validate(batch, reader.settings().limits)) {
    warn_skipped(reader, r, *problem);
    return false;
  }
  feed.add_ranges(batch.robot_id(), to_mapper_ranges(batch));
  return true;
}

bool feed_journal_record(const JournalReader& reader, const JournalRecord& r, BackendFeed& feed) {
  switch (r.type) {
    case RecordType::kKeyframe: return feed_keyframe(reader, r, reader.keyframe(r), feed);
    case RecordType::kKeyframeCloud: return feed_cloud(reader, r, reader.cloud(r), feed);
    case RecordType::kRangeBatch: return feed_range_batch(reader, r, reader.range_batch(r), feed);
    case RecordType::kUpdate: feed.update(); return true;
    case RecordType::kFinish: return true;
  }
  return true;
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
