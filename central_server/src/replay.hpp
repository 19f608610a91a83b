#pragma once
// `central_server --replay DIR --out OUT`: the back end rerun on DIR/backend_journal.bin without
// DDS, fed in the journal's order and updated at its markers, so a mission can be bisected and a
// change to the back end compared on the same input.
#include <string>

#include "backend_outputs.hpp"

namespace colrio::server {

/// Writes to out_dir what the live server writes of the mapper (robot_<id>.tum, graph.g2o,
/// ranges.csv, the map in `map_format`) and summary.json (its backend and robots parts, the input's counts, and a
/// "replay" part; nothing live-only: traffic, link, uptime, rejections, robots' liveliness).
/// Progress goes to the log every 10 % of the file. Throws JournalError for a bad journal, and
/// std::runtime_error when out_dir is the replayed directory or cannot be written.
/// With `record_path`, the swarm view after every update goes there as MCAP (mission_recording.hpp),
/// as the live server's --record did.
void replay_journal(const std::string& dir, const std::string& out_dir, MapFormat map_format = MapFormat::kPcd,
                    const std::string& record_path = "");

}  // namespace colrio::server
