#pragma once
// rosbag2's sqlite3 storage (.db3), every schema from Foxy to Jazzy: the tables `topics` and
// `messages` always; `schema`, `metadata`, `message_definitions` and the `offered_qos_profiles`
// column only in later versions, so the reader asks sqlite which exist. Messages are read with one
// statement ordered by (timestamp, id), a row at a time.
//
// The file is opened read-only, and declared immutable unless a -journal or -wal file lies next
// to it (then sqlite reads those too), so nothing is created beside it; a bag still being recorded
// without a journal on disk may therefore read as corrupt. Topics are in topics.id order;
// message_count is counted at open (one pass over the table that skips the bodies, since rosbag2
// stores no per-file count). Only serialization format cdr is accepted.
// Errors name the file, sqlite's message and, for a bad row, the topic and message index: a file
// that is not sqlite, truncated or corrupt, a missing table or column, a negative timestamp (at
// open), a row whose topic_id the topics table lacks (when reached; reading may go on after it).
// select() restarts the stream.
#include <filesystem>
#include <memory>

#include "colrio/bag/bag_reader.hpp"

namespace colrio::bag {

std::unique_ptr<BagReader> open_rosbag2_sqlite(const std::filesystem::path& db3);

}  // namespace colrio::bag
