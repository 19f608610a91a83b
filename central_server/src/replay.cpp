#include "replay.hpp"

#include <filesystem>
#include <fstream>
#include <stdexcept>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "backend_feed.hpp"
#include "backend_journal.hpp"
#include "backend_outputs.hpp"
#include "message_to_mapper.hpp"
#include "validation.hpp"
#include "view_outputs.hpp"

namespace colrio::server {

namespace fs = std::filesystem;

namespace {

/// Feeds one keyframe or range batch as the live server did: validated again (which decodes the
/// cloud) and converted by the same functions. A sample this build rejects was accepted by the
/// server that wrote the journal: the replay can no longer be faithful, and says so.
bool feed_sample(const JournalReader& reader, const JournalRecord& r, BackendFeed& feed) {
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
    spdlog::warn("journal '{}': record {} at offset {}: this build rejects the {} ({}: {}); skipped, so the replay "
                 "differs from the live run", reader.path(), r.number, r.offset, to_string(r.type),
                 to_string(problem->reason), problem->detail);
  return !problem;
}

void log_progress(const JournalReader& reader, const JournalRecord& r, const FedInput& fed, int& next_tenth) {
  const int tenth = reader.size() ? static_cast<int>(10 * reader.offset() / reader.size()) : 10;
  if (tenth < next_tenth) return;
  next_tenth = tenth + 1;
  spdlog::info("replay: {} % ({} of {} bytes): {} records, {} keyframes, {} range batches, {} updates", 10 * tenth,
               reader.offset(), reader.size(), r.number, fed.keyframes, fed.range_batches, fed.updates);
}

}  // namespace

void replay_journal(const std::string& dir, const std::string& out_dir, MapFormat map_format,
                    const std::string& record_path) {
  std::error_code ec;
  if (fs::exists(out_dir, ec) && fs::equivalent(dir, out_dir, ec))
    throw std::runtime_error("--out '" + out_dir + "' is the replayed directory: its live outputs would be overwritten");
  JournalReader reader((fs::path(dir) / kJournalFile).string());
  spdlog::info("replay: '{}', {} bytes, settings {}", reader.path(), reader.size(), to_json(reader.settings()).dump());
  fs::create_directories(out_dir, ec);
  if (ec) throw std::runtime_error("cannot create output directory '" + out_dir + "': " + ec.message());
  BackendFeed feed(reader.settings());
  ViewOutputs view(reader.settings().view, nullptr, record_path);
  JournalRecord r;
  std::size_t records = 0, skipped = 0;
  int next_tenth = 1;
  while (reader.next(r)) {
    ++records;
    if (r.type == RecordType::kKeyframe || r.type == RecordType::kRangeBatch) {
      if (!feed_sample(reader, r, feed)) ++skipped;
    } else if (r.type == RecordType::kUpdate) {
      feed.update();
      view.after_update(feed.mapper(), feed.newest_stamp());
    }
    log_progress(reader, r, feed.fed(), next_tenth);
  }
  if (!reader.truncation().empty())
    spdlog::warn("journal '{}': {} (a server killed while writing it): replayed the {} complete records before it",
                 reader.path(), reader.truncation(), records);
  else if (!reader.finished())
    spdlog::warn("journal '{}' has no finish marker (its server did not stop normally): replayed all {} records",
                 reader.path(), records);
  feed.finish();
  view.after_update(feed.mapper(), feed.newest_stamp(), true);
  nlohmann::json summary = write_mapper_outputs(feed, out_dir, reader.settings().map_voxel_m, map_format);
  const FedInput& fed = feed.fed();
  summary["keyframes"] = fed.keyframes;
  summary["range_batches"] = fed.range_batches;
  summary["ranges"] = fed.ranges;
  summary["replay"] = {{"journal", reader.path()},
                       {"records", records},
                       {"complete", reader.finished()},
                       {"truncation", reader.truncation().empty() ? nlohmann::json() : nlohmann::json(reader.truncation())},
                       {"skipped", skipped}};
  summary["view"] = view.summary();
  std::ofstream out(out_dir + "/summary.json");
  out << summary.dump(2) << '\n';
  if (!out) throw std::runtime_error("cannot write '" + out_dir + "/summary.json'");
  spdlog::info("replay: {} records, {} keyframes, {} range batches, {} updates; outputs in '{}'", records,
               fed.keyframes, fed.range_batches, fed.updates, out_dir);
}

}  // namespace colrio::server
