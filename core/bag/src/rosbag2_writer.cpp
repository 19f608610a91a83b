#include "colrio/bag/rosbag2_writer.hpp"

#include <algorithm>
#include <fstream>
#include <sstream>

#include <sqlite3.h>

#include "colrio/bag/bag_error.hpp"

namespace colrio::bag {
namespace {

// Humble's statements, byte for byte: sqlite keeps the text, and tools compare it.
constexpr const char* kCreateTables[] = {
    "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY,ros_distro TEXT NOT NULL);",
    "CREATE TABLE metadata(id INTEGER PRIMARY KEY,metadata_version INTEGER NOT NULL,metadata TEXT NOT NULL);",
    "CREATE TABLE topics(id INTEGER PRIMARY KEY,name TEXT NOT NULL,type TEXT NOT NULL,"
    "serialization_format TEXT NOT NULL,offered_qos_profiles TEXT NOT NULL);",
    "CREATE TABLE messages(id INTEGER PRIMARY KEY,topic_id INTEGER NOT NULL,timestamp INTEGER NOT NULL, "
    "data BLOB NOT NULL);",
    "CREATE INDEX timestamp_idx ON messages (timestamp ASC);",
    "INSERT INTO schema (schema_version, ros_distro) VALUES (3, 'humble');",
};
constexpr int kMetadataVersion = 5;

bool only_chars(const std::string& s, const char* extra) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [&](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
           std::string_view(extra).find(c) != std::string_view::npos;
  });
}

/// A YAML scalar: plain when it is a simple name, double-quoted (escaped) otherwise.
std::string yaml_scalar(const std::string& s) {
  if (only_chars(s, "._-/")) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

/// The bag directory without a trailing separator, so that its name is the file's stem.
std::filesystem::path clean_directory(const std::filesystem::path& dir) {
  std::filesystem::path p = dir.lexically_normal();
  if (!p.has_filename()) p = p.parent_path();
  return p;
}

}  // namespace

Rosbag2Writer::Rosbag2Writer(const std::filesystem::path& dir, Rosbag2WriterOptions options)
    : dir_(clean_directory(dir)), options_(options) {
  if (dir_.filename().empty() || dir_.filename() == "." || dir_.filename() == "..") {
    fail("a bag directory needs a name (its .db3 is named after it)");
  }
  db_path_ = dir_ / (dir_.filename().string() + "_0.db3");
  options_.messages_per_transaction = std::max<std::size_t>(1, options_.messages_per_transaction);
  std::error_code ec;
  std::filesystem::create_directories(dir_, ec);
  if (ec) fail("cannot create the bag directory: " + ec.message());
  for (const auto& existing : {dir_ / "metadata.yaml", db_path_}) {
    if (!std::filesystem::exists(existing, ec)) continue;
    if (!options_.overwrite) fail("a bag is already there (" + existing.filename().string() + ")");
    if (!std::filesystem::remove(existing, ec)) fail("cannot remove " + existing.string() + ": " + ec.message());
  }
  if (sqlite3_open_v2(db_path_.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr) != SQLITE_OK) {
    const std::string why = db_ ? sqlite3_errmsg(db_) : "out of memory";
    release();
    fail("cannot create: " + why);
  }
  try {
    // rosbag2's write pragmas: the journal in memory, no fsync per transaction.
    exec("PRAGMA journal_mode=MEMORY;");
    exec("PRAGMA synchronous=OFF;");
    for (const char* sql : kCreateTables) exec(sql);
    insert_topic_ = prepare(
        "INSERT INTO topics (id, name, type, serialization_format, offered_qos_profiles) VALUES (?, ?, ?, ?, '');");
    insert_message_ = prepare("INSERT INTO messages (timestamp, topic_id, data) VALUES (?, ?, ?);");
    exec("BEGIN TRANSACTION;");
  } catch (const BagError&) {
    release();
    throw;
  }
}

Rosbag2Writer::~Rosbag2Writer() {
  try {
    close();
  } catch (const BagError&) {
    // Reported by an explicit close(); a destructor must not throw.
  }
}

void Rosbag2Writer::fail(const std::string& what) const {
  throw BagError((db_path_.empty() ? dir_ : db_path_).string(), what);
}

void Rosbag2Writer::exec(const char* sql) {
  char* error = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &error) != SQLITE_OK) {
    const std::string why = error ? error : sqlite3_errmsg(db_);
    sqlite3_free(error);
    fail(std::string("sqlite: ") + why + " (in: " + sql + ")");
  }
}

sqlite3_stmt* Rosbag2Writer::prepare(const char* sql) {
  sqlite3_stmt* statement = nullptr;
  if (sqlite3_prepare_v2(db_, sql, -1, &statement, nullptr) != SQLITE_OK) {
    fail(std::string("sqlite: ") + sqlite3_errmsg(db_) + " (in: " + sql + ")");
  }
  return statement;
}

void Rosbag2Writer::step_and_reset(sqlite3_stmt* statement, const char* what) {
  const int rc = sqlite3_step(statement);
  sqlite3_reset(statement);
  sqlite3_clear_bindings(statement);
  if (rc != SQLITE_DONE) fail(std::string("sqlite: cannot insert ") + what + ": " + sqlite3_errmsg(db_));
}

std::size_t Rosbag2Writer::add_topic(const std::string& name, const std::string& type,
                                     const std::string& serialization_format) {
  if (!db_) fail("add_topic after close");
  if (!only_chars(name, "_/~") || name.front() != '/') fail("'" + name + "' is not a ROS topic name");
  if (!only_chars(type, "_/")) fail("'" + type + "' is not a ROS message type");
  if (!only_chars(serialization_format, "_")) fail("'" + serialization_format + "' is not a serialization format");
  for (const Topic& t : topics_) {
    if (t.name == name) fail("topic " + name + " added twice");
  }
  topics_.push_back({name, type, serialization_format});
  sqlite3_bind_int64(insert_topic_, 1, static_cast<sqlite3_int64>(topics_.size()));
  sqlite3_bind_text(insert_topic_, 2, name.c_str(), -1, SQLITE_TRANSIENT);
  sqlite3_bind_text(insert_topic_, 3, type.c_str(), -1, SQLITE_TRANSIENT);
  sqlite3_bind_text(insert_topic_, 4, serialization_format.c_str(), -1, SQLITE_TRANSIENT);
  step_and_reset(insert_topic_, "a topic");
  return topics_.size() - 1;
}

void Rosbag2Writer::write(std::size_t topic, std::int64_t receive_time_ns, const std::uint8_t* data,
                          std::size_t size) {
  if (!db_) fail("write after close");
  if (topic >= topics_.size()) fail("write to unknown topic index " + std::to_string(topic));
  sqlite3_bind_int64(insert_message_, 1, receive_time_ns);
  sqlite3_bind_int64(insert_message_, 2, static_cast<sqlite3_int64>(topic + 1));
  // A zero-length blob, not NULL, for an empty message (the column is NOT NULL).
  if (size == 0) sqlite3_bind_zeroblob(insert_message_, 3, 0);
  else sqlite3_bind_blob64(insert_message_, 3, data, size, SQLITE_STATIC);
  step_and_reset(insert_message_, ("message " + std::to_string(topics_[topic].count) + " of " +
                                   topics_[topic].name).c_str());
  first_ns_ = message_count_ == 0 ? receive_time_ns : std::min(first_ns_, receive_time_ns);
  last_ns_ = message_count_ == 0 ? receive_time_ns : std::max(last_ns_, receive_time_ns);
  ++topics_[topic].count;
  ++message_count_;
  if (++in_transaction_ >= options_.messages_per_transaction) commit_and_begin();
}

void Rosbag2Writer::commit_and_begin() {
  exec("COMMIT;");
  exec("BEGIN TRANSACTION;");
  in_transaction_ = 0;
}

std::string Rosbag2Writer::metadata_text() const {
  const std::int64_t duration = last_ns_ - first_ns_;
  const std::string db3 = yaml_scalar(db_path_.filename().string());
  std::ostringstream y;
  y << "version: " << kMetadataVersion << "\nstorage_identifier: sqlite3\n"
    << "duration:\n  nanoseconds: " << duration << "\n"
    << "starting_time:\n  nanoseconds_since_epoch: " << first_ns_ << "\n"
    << "message_count: " << message_count_ << "\n"
    << "topics_with_message_count:" << (topics_.empty() ? " []" : "") << "\n";
  for (const Topic& t : topics_) {
    y << "  - topic_metadata:\n      name: " << t.name << "\n      type: " << t.type
      << "\n      serialization_format: " << t.serialization_format << "\n      offered_qos_profiles: \"\"\n"
      << "    message_count: " << t.count << "\n";
  }
  y << "compression_format: \"\"\ncompression_mode: \"\"\n"
    << "relative_file_paths:\n  - " << db3 << "\n"
    << "files:\n  - path: " << db3 << "\n"
    << "    starting_time:\n      nanoseconds_since_epoch: " << first_ns_ << "\n"
    << "    duration:\n      nanoseconds: " << duration << "\n"
    << "    message_count: " << message_count_ << "\n";
  return y.str();
}

void Rosbag2Writer::finish() {
  exec("COMMIT;");
  const std::string text = metadata_text();
  sqlite3_stmt* insert = prepare("INSERT INTO metadata (id, metadata_version, metadata) VALUES (1, ?, ?);");
  sqlite3_bind_int(insert, 1, kMetadataVersion);
  sqlite3_bind_text(insert, 2, text.c_str(), -1, SQLITE_TRANSIENT);
  const int rc = sqlite3_step(insert);
  sqlite3_finalize(insert);
  if (rc != SQLITE_DONE) fail(std::string("sqlite: cannot insert the metadata: ") + sqlite3_errmsg(db_));
  release();
  std::ofstream yaml(dir_ / "metadata.yaml", std::ios::binary | std::ios::trunc);
  yaml << "rosbag2_bagfile_information:\n";
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) yaml << "  " << line << "\n";
  yaml.close();
  if (!yaml) throw BagError((dir_ / "metadata.yaml").string(), "cannot write the bag's metadata.yaml");
}

void Rosbag2Writer::release() {
  sqlite3_finalize(insert_message_);
  sqlite3_finalize(insert_topic_);
  insert_message_ = insert_topic_ = nullptr;
  if (db_) sqlite3_close(db_);
  db_ = nullptr;
}

void Rosbag2Writer::close() {
  if (!db_) return;
  try {
    finish();
  } catch (const BagError&) {
    release();
    throw;
  }
}

}  // namespace colrio::bag
