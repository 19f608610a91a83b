#pragma once
// Writes a rosbag2 bag as ROS 2 Humble's sqlite3 storage does: DIR/<DIR name>_0.db3 with Humble's
// tables byte for byte (schema (3, 'humble'), metadata, topics with offered_qos_profiles, messages,
// the index timestamp_idx), and on close the version-5 metadata, both as the `metadata` row and as
// DIR/metadata.yaml. Messages are inserted inside one transaction per `messages_per_transaction`
// (what makes sqlite fast), so at most that many are lost if the process dies. Errors throw
// BagError naming the file.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

struct sqlite3;
struct sqlite3_stmt;

namespace colrio::bag {

struct Rosbag2WriterOptions {
  std::size_t messages_per_transaction = 1000;
  /// Replace the metadata.yaml and .db3 of an existing bag in DIR; otherwise an existing
  /// metadata.yaml or .db3 there is an error (as `ros2 bag record` refuses an existing directory).
  bool overwrite = false;
};

class Rosbag2Writer {
 public:
  /// Creates DIR (and its parents) and the .db3 in it.
  explicit Rosbag2Writer(const std::filesystem::path& dir, Rosbag2WriterOptions options = {});
  Rosbag2Writer(const Rosbag2Writer&) = delete;
  Rosbag2Writer& operator=(const Rosbag2Writer&) = delete;
  /// Closes the bag if close() was not called (an error there is lost: call close() to see it).
  ~Rosbag2Writer();

  /// A topic; the returned index is what write() takes (sqlite topic id = index + 1). Topic names
  /// must be ROS names (letters, digits, '_', '/', '~'); types like "sensor_msgs/msg/Imu".
  std::size_t add_topic(const std::string& name, const std::string& type,
                        const std::string& serialization_format = "cdr");

  /// One serialised message (cdr_writer.hpp for "cdr") received at `receive_time_ns`.
  void write(std::size_t topic, std::int64_t receive_time_ns, const std::uint8_t* data, std::size_t size);

  /// Commits, writes the metadata row and metadata.yaml, closes the database. Idempotent.
  void close();

  const std::filesystem::path& directory() const { return dir_; }
  const std::filesystem::path& db_path() const { return db_path_; }

 private:
  struct Topic {
    std::string name, type, serialization_format;
    std::uint64_t count = 0;
  };

  void exec(const char* sql);
  sqlite3_stmt* prepare(const char* sql);
  void step_and_reset(sqlite3_stmt* statement, const char* what);
  [[noreturn]] void fail(const std::string& what) const;
  void commit_and_begin();
  /// The version-5 bag information, keys at column 0 (the metadata row; metadata.yaml indents it).
  std::string metadata_text() const;
  void finish();
  void release();

  std::filesystem::path dir_, db_path_;
  Rosbag2WriterOptions options_;
  sqlite3* db_ = nullptr;
  sqlite3_stmt* insert_message_ = nullptr;
  sqlite3_stmt* insert_topic_ = nullptr;
  std::vector<Topic> topics_;
  std::uint64_t in_transaction_ = 0, message_count_ = 0;
  std::int64_t first_ns_ = 0, last_ns_ = 0;
};

}  // namespace colrio::bag
