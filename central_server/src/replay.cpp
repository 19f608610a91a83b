#include "replay.hpp"

#include <filesystem>
#include <fstream>
#include <stdexcept>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "backend_feed.hpp"
#include "backend_journal.hpp"
#include "backend_outputs.hpp"
#include "journal_feed.hpp"
#include "view_outputs.hpp"

namespace colrio::server {

namespace fs = std::filesystem;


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
    if (!feed_journal_record(reader, r, feed)) ++skipped;
    if (r.type == RecordType::kUpdate) view.after_update(feed.mapper(), feed.newest_stamp());
    log_journal_progress("replay", reader, r, feed.fed(), next_tenth);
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
  summary["clouds"] = fed.clouds;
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
  spdlog::info("replay: {} records, {} keyframes, {} clouds, {} range batches, {} updates; outputs in '{}'", records,
               fed.keyframes, fed.clouds, fed.range_batches, fed.updates, out_dir);
}

}  // namespace colrio::server
