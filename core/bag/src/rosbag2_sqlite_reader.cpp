// rosbag2's sqlite3 storage. The file is opened read-only (and immutable when no journal lies next
// to it, so sqlite neither locks nor tries to create files in a read-only directory). Messages are
// streamed by one statement over the timestamp index, (timestamp, id) order, and each body is
// copied straight into the caller's buffer through sqlite's incremental blob I/O.
#include <sqlite3.h>

#include <cstdio>
#include <optional>
#include <set>
#include <system_error>
#include <unordered_map>

#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/rosbag2_sqlite.hpp"

namespace colrio::bag {
namespace {

namespace fs = std::filesystem;

struct DbCloser {
  void operator()(sqlite3* db) const { sqlite3_close_v2(db); }
};
struct StatementFinalizer {
  void operator()(sqlite3_stmt* statement) const { sqlite3_finalize(statement); }
};
struct BlobCloser {
  void operator()(sqlite3_blob* blob) const { sqlite3_blob_close(blob); }
};
using Db = std::unique_ptr<sqlite3, DbCloser>;
using Statement = std::unique_ptr<sqlite3_stmt, StatementFinalizer>;
using Blob = std::unique_ptr<sqlite3_blob, BlobCloser>;

// "file:" URI of `file`, percent-encoding what a URI may not hold literally.
std::string sqlite_uri(const fs::path& file, bool immutable) {
  std::string uri = "file:";
  for (const unsigned char c : fs::absolute(file).string()) {
    const bool plain = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                       c == '/' || c == '-' || c == '_' || c == '.' || c == '~';
    if (plain) {
      uri += static_cast<char>(c);
    } else {
      char escaped[4];
      std::snprintf(escaped, sizeof escaped, "%%%02X", c);
      uri += escaped;
    }
  }
  return uri + (immutable ? "?immutable=1" : "?mode=ro");
}

// A hot journal or a WAL next to the file holds data sqlite must see, so only then is the file
// opened as a normal read-only database; otherwise it is declared immutable.
bool has_journal(const fs::path& file) {
  std::error_code ec;
  return fs::exists(file.string() + "-journal", ec) || fs::exists(file.string() + "-wal", ec);
}

std::string column_text(sqlite3_stmt* statement, int column) {
  const auto* text = sqlite3_column_text(statement, column);
  return text ? reinterpret_cast<const char*>(text) : std::string();
}

class Rosbag2SqliteReader final : public BagReader {
 public:
  explicit Rosbag2SqliteReader(fs::path db3);

  const std::vector<TopicInfo>& topics() const override { return topics_; }
  void select(const std::vector<std::string>& topic_names) override;
  bool next(BagMessage& message) override;
  const fs::path& path() const override { return path_; }
  std::int64_t start_time_ns() const override { return start_ns_; }
  std::int64_t end_time_ns() const override { return end_ns_; }

 private:
  [[noreturn]] void fail(const std::string& what) const;
  Statement prepare(const std::string& sql, const char* doing = nullptr) const;
  bool step(sqlite3_stmt* statement, const char* doing) const;
  std::set<std::string> columns_of(const std::string& table) const;
  void check_schema() const;
  void read_topics();
  void count_messages();
  void read_time_range();
  void start_stream();
  void read_body(std::int64_t rowid, std::size_t topic, std::uint64_t index,
                 std::vector<std::uint8_t>& data);

  fs::path path_;
  Db db_;
  std::vector<TopicInfo> topics_;
  std::unordered_map<std::int64_t, std::size_t> topic_by_id_;  // sqlite topics.id -> topics_ index
  std::vector<std::int64_t> topic_ids_;                        // topics_ index -> sqlite topics.id
  std::vector<std::size_t> selected_;                          // empty: every topic
  std::int64_t start_ns_ = 0, end_ns_ = 0;

  Statement stream_;
  Blob blob_;
  bool finished_ = false;
  std::optional<BagError> broken_;  // a storage error ends the stream; later calls rethrow it
  std::vector<std::uint64_t> next_index_;
  std::int64_t last_rowid_ = -1;
};

Rosbag2SqliteReader::Rosbag2SqliteReader(fs::path db3) : path_(std::move(db3)) {
  std::error_code ec;
  if (!fs::exists(path_, ec)) throw BagError(path_.string(), "no such file");
  if (!fs::is_regular_file(path_, ec)) throw BagError(path_.string(), "not a regular file");
  sqlite3* raw = nullptr;
  const int flags = SQLITE_OPEN_READONLY | SQLITE_OPEN_URI | SQLITE_OPEN_NOMUTEX;
  const int rc = sqlite3_open_v2(sqlite_uri(path_, !has_journal(path_)).c_str(), &raw, flags, nullptr);
  db_.reset(raw);
  if (rc != SQLITE_OK) fail("cannot open as sqlite3");
  check_schema();
  read_topics();
  count_messages();
  read_time_range();
}

void Rosbag2SqliteReader::fail(const std::string& what) const {
  throw BagError(path_.string(), what + ": " + (db_ ? sqlite3_errmsg(db_.get()) : "out of memory"));
}

// Preparing the first statement is where sqlite first reads the file (and finds it is none).
Statement Rosbag2SqliteReader::prepare(const std::string& sql, const char* doing) const {
  sqlite3_stmt* raw = nullptr;
  if (sqlite3_prepare_v2(db_.get(), sql.c_str(), -1, &raw, nullptr) != SQLITE_OK) {
    fail(doing ? std::string(doing) : "preparing \"" + sql + "\"");
  }
  return Statement(raw);
}

// One step of a query run while opening: true for a row, false when done.
bool Rosbag2SqliteReader::step(sqlite3_stmt* statement, const char* doing) const {
  const int rc = sqlite3_step(statement);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  fail(doing);
}

std::set<std::string> Rosbag2SqliteReader::columns_of(const std::string& table) const {
  Statement query = prepare("SELECT name FROM pragma_table_info(?1)");
  sqlite3_bind_text(query.get(), 1, table.c_str(), -1, SQLITE_TRANSIENT);
  std::set<std::string> columns;
  while (step(query.get(), "reading the schema")) columns.insert(column_text(query.get(), 0));
  return columns;
}

// Foxy to Jazzy differ in tables (schema, metadata, message_definitions) and topic columns
// (offered_qos_profiles, type_description_hash); the reader needs only what all of them have.
void Rosbag2SqliteReader::check_schema() const {
  Statement query = prepare("SELECT name FROM sqlite_master WHERE type = 'table'", "reading the schema");
  std::set<std::string> tables;
  while (step(query.get(), "reading the schema")) tables.insert(column_text(query.get(), 0));
  const std::pair<const char*, std::vector<const char*>> required[] = {
      {"topics", {"id", "name", "type", "serialization_format"}},
      {"messages", {"id", "topic_id", "timestamp", "data"}}};
  for (const auto& [table, needed] : required) {
    if (!tables.count(table)) {
      throw BagError(path_.string(), std::string("not a rosbag2 bag: no table '") + table + "'");
    }
    const auto columns = columns_of(table);
    for (const char* column : needed) {
      if (!columns.count(column)) {
        throw BagError(path_.string(), std::string("not a rosbag2 bag: table '") + table +
                                           "' has no column '" + column + "'");
      }
    }
  }
}

void Rosbag2SqliteReader::read_topics() {
  Statement query = prepare("SELECT id, name, type, serialization_format FROM topics ORDER BY id");
  std::set<std::string> names;
  while (step(query.get(), "reading the topics table")) {
    const std::int64_t id = sqlite3_column_int64(query.get(), 0);
    TopicInfo topic{column_text(query.get(), 1), column_text(query.get(), 2), Serialization::Cdr, 0};
    const std::string format = column_text(query.get(), 3);
    const std::string where = "topics.id " + std::to_string(id);
    if (topic.name.empty()) throw BagError(path_.string(), where + " has no name");
    if (topic.type.empty()) throw BagError(path_.string(), where + " has no type", topic.name);
    if (format != "cdr") {
      throw BagError(path_.string(), "serialization format '" + format + "' is not supported (only cdr)",
                     topic.name);
    }
    if (!names.insert(topic.name).second) {
      throw BagError(path_.string(), "the topics table lists the name twice", topic.name);
    }
    topic_by_id_[id] = topics_.size();
    topic_ids_.push_back(id);
    topics_.push_back(std::move(topic));
  }
}

// rosbag2 keeps no per-file count (the metadata table, where there is one, describes the whole
// bag), so count: one pass over the table b-tree, which never touches the bodies' overflow pages.
// Rows with an unknown topic_id are reported when the stream reaches them.
void Rosbag2SqliteReader::count_messages() {
  Statement query = prepare("SELECT topic_id FROM messages");
  while (step(query.get(), "counting the messages")) {
    const auto it = topic_by_id_.find(sqlite3_column_int64(query.get(), 0));
    if (it != topic_by_id_.end()) ++topics_[it->second].message_count;
  }
}

// The first row in stream order and MAX(timestamp): each read from one end of the timestamp index.
void Rosbag2SqliteReader::read_time_range() {
  Statement first = prepare("SELECT rowid, topic_id, timestamp FROM messages ORDER BY timestamp, id LIMIT 1");
  if (!step(first.get(), "reading the first timestamp")) return;  // an empty bag: (0, 0)
  Statement last = prepare("SELECT MAX(timestamp) FROM messages");
  step(last.get(), "reading the last timestamp");
  if (sqlite3_column_type(first.get(), 2) != SQLITE_INTEGER ||
      sqlite3_column_type(last.get(), 0) != SQLITE_INTEGER) {
    throw BagError(path_.string(), "messages.timestamp holds a value that is not an integer");
  }
  start_ns_ = sqlite3_column_int64(first.get(), 2);
  end_ns_ = sqlite3_column_int64(last.get(), 0);
  if (start_ns_ >= 0) return;
  // Name the first offending message: its index is the number of earlier rows of its topic,
  // which can only share its (minimal) timestamp.
  const std::int64_t rowid = sqlite3_column_int64(first.get(), 0);
  const auto it = topic_by_id_.find(sqlite3_column_int64(first.get(), 1));
  const std::string what = "negative receive timestamp " + std::to_string(start_ns_) +
                           " (messages row " + std::to_string(rowid) + ")";
  if (it == topic_by_id_.end()) throw BagError(path_.string(), what);
  Statement earlier = prepare(
      "SELECT COUNT(*) FROM messages WHERE timestamp = ?1 AND topic_id = ?2 AND id < "
      "(SELECT id FROM messages WHERE rowid = ?3)");
  sqlite3_bind_int64(earlier.get(), 1, start_ns_);
  sqlite3_bind_int64(earlier.get(), 2, topic_ids_[it->second]);
  sqlite3_bind_int64(earlier.get(), 3, rowid);
  step(earlier.get(), "locating the negative timestamp");
  throw BagError(path_.string(), what, topics_[it->second].name,
                 static_cast<std::uint64_t>(sqlite3_column_int64(earlier.get(), 0)));
}

void Rosbag2SqliteReader::select(const std::vector<std::string>& topic_names) {
  std::vector<std::size_t> selected;
  for (const auto& name : topic_names) {
    const long topic = find_topic(name);
    if (topic < 0) throw BagError(path_.string(), "no such topic in the bag", name);
    selected.push_back(static_cast<std::size_t>(topic));
  }
  selected_ = std::move(selected);
  stream_.reset();  // the next next() starts over with the new selection
}

// The filter is a literal list of integer ids, so no user text enters the SQL.
void Rosbag2SqliteReader::start_stream() {
  std::string sql = "SELECT rowid, topic_id, timestamp FROM messages";
  for (std::size_t i = 0; i < selected_.size(); ++i) {
    sql += (i == 0 ? " WHERE topic_id IN (" : ", ") + std::to_string(topic_ids_[selected_[i]]);
  }
  if (!selected_.empty()) sql += ")";
  stream_ = prepare(sql + " ORDER BY timestamp, id");
  next_index_.assign(topics_.size(), 0);
  finished_ = false;
  broken_.reset();
  last_rowid_ = -1;
}

bool Rosbag2SqliteReader::next(BagMessage& message) {
  if (!stream_) start_stream();
  if (broken_) throw *broken_;
  if (finished_) return false;  // stepping a finished statement again would restart it
  const int rc = sqlite3_step(stream_.get());
  if (rc == SQLITE_DONE) {
    finished_ = true;
    return false;
  }
  if (rc != SQLITE_ROW) {
    const std::string after = last_rowid_ < 0 ? "the first message row"
                                              : "the row after messages row " + std::to_string(last_rowid_);
    broken_.emplace(path_.string(), "reading " + after + ": " + sqlite3_errmsg(db_.get()));
    throw *broken_;
  }
  const std::int64_t rowid = last_rowid_ = sqlite3_column_int64(stream_.get(), 0);
  const auto it = topic_by_id_.find(sqlite3_column_int64(stream_.get(), 1));
  if (it == topic_by_id_.end()) {
    throw BagError(path_.string(), "messages row " + std::to_string(rowid) + " has topic_id " +
                                       std::to_string(sqlite3_column_int64(stream_.get(), 1)) +
                                       ", which the topics table does not list");
  }
  const std::size_t topic = it->second;
  const std::uint64_t index = next_index_[topic]++;
  const bool integer = sqlite3_column_type(stream_.get(), 2) == SQLITE_INTEGER;  // before any conversion
  const std::int64_t time = sqlite3_column_int64(stream_.get(), 2);
  if (!integer || time < 0) {
    throw BagError(path_.string(), "bad receive timestamp '" + column_text(stream_.get(), 2) + "'",
                   topics_[topic].name, index);
  }
  read_body(rowid, topic, index, message.data);
  message.topic = topic;
  message.receive_time_ns = time;
  message.index = index;
  return true;
}

// Incremental blob I/O copies the body from the pages into `data` once, with no
// intermediate copy, and reuses `data`'s capacity.
void Rosbag2SqliteReader::read_body(std::int64_t rowid, std::size_t topic, std::uint64_t index,
                                    std::vector<std::uint8_t>& data) {
  int rc = SQLITE_OK;
  if (blob_) {
    rc = sqlite3_blob_reopen(blob_.get(), rowid);
  } else {
    sqlite3_blob* raw = nullptr;
    rc = sqlite3_blob_open(db_.get(), "main", "messages", "data", rowid, 0, &raw);
    blob_.reset(raw);
  }
  if (rc == SQLITE_OK) {
    const int size = sqlite3_blob_bytes(blob_.get());
    data.resize(static_cast<std::size_t>(size));
    if (size > 0) rc = sqlite3_blob_read(blob_.get(), data.data(), size, 0);
  }
  if (rc != SQLITE_OK) {
    const std::string what = std::string("reading the body: ") + sqlite3_errmsg(db_.get());
    blob_.reset();  // a failed reopen leaves the handle unusable
    throw BagError(path_.string(), what, topics_[topic].name, index);
  }
}

}  // namespace

std::unique_ptr<BagReader> open_rosbag2_sqlite(const std::filesystem::path& db3) {
  return std::make_unique<Rosbag2SqliteReader>(db3);
}

}  // namespace colrio::bag
