#pragma once
// One journal record into the back end, as the live server fed it: a replay (replay.hpp) and a
// restarted server resuming its journal (central_server.hpp) feed records the same way.
#include "backend_feed.hpp"
#include "backend_journal.hpp"

namespace colrio::server {

/// A keyframe, keyframe cloud or range batch, validated again (which decodes a cloud) and converted by the
/// live server's functions; an update marker runs the update. A sample this build rejects was
/// accepted by the server that wrote the journal: it is skipped with a warning (the state then
/// differs from that server's), and false is returned. Finish markers are left to the caller.
bool feed_journal_record(const JournalReader& reader, const JournalRecord& record, BackendFeed& feed);
/// The same for a keyframe, cloud or range batch already read from `record` (a caller that also needs it).
bool feed_keyframe(const JournalReader& reader, const JournalRecord& record, const msgs::Keyframe& keyframe,
                   BackendFeed& feed);
bool feed_cloud(const JournalReader& reader, const JournalRecord& record, const msgs::KeyframeCloud& cloud,
                BackendFeed& feed);
bool feed_range_batch(const JournalReader& reader, const JournalRecord& record, const msgs::RangeBatch& batch,
                      BackendFeed& feed);

/// "WHAT: 30 % (... of ... bytes): N records, ..." at every tenth of the file read; `next_tenth`
/// starts at 1.
void log_journal_progress(const char* what, const JournalReader& reader, const JournalRecord& record,
                          const FedInput& fed, int& next_tenth);

}  // namespace colrio::server
