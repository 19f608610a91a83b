#pragma once
// Writes a ROS 1 bag, format 2.0, as `rosbag record` does without compression: the version line,
// a bag header record padded to 4096 bytes (rewritten on close with the index position and the
// counts), chunks of records each followed by its index data records (one per connection in the
// chunk), and at the end the index: every connection record, then one chunk info record per chunk.
// A connection's record also goes into the first chunk that uses it. Only the chunk being filled is
// held in memory. Errors throw BagError naming the file.
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "colrio/bag/ros1_message_types.hpp"

namespace colrio::bag {

struct Ros1BagWriterOptions {
  /// A chunk is closed once its records pass this many bytes (rosbag's default, 768 KiB).
  std::size_t chunk_threshold = 768 * 1024;
};

class Ros1BagWriter {
 public:
  /// Creates (or truncates) `file`.
  explicit Ros1BagWriter(const std::filesystem::path& file, Ros1BagWriterOptions options = {});
  Ros1BagWriter(const Ros1BagWriter&) = delete;
  Ros1BagWriter& operator=(const Ros1BagWriter&) = delete;
  /// Closes the bag if close() was not called (an error there is lost: call close() to see it).
  ~Ros1BagWriter();

  /// A connection for `topic`; the returned id is what write() takes.
  std::uint32_t add_connection(const std::string& topic, const Ros1MessageType& type);

  /// One serialised message (ros1_writer.hpp) received at `time_ns` (ns since the epoch, within
  /// ROS 1 time: uint32 seconds). Times must not decrease: readers bisect the index by time.
  void write(std::uint32_t connection, std::int64_t time_ns, const std::uint8_t* data, std::size_t size);

  /// Writes the last chunk and the index, and completes the bag header. Idempotent.
  void close();

  const std::filesystem::path& path() const { return path_; }

 private:
  struct Connection {
    std::string topic;
    Ros1MessageType type;
    bool in_bag = false;  // its record has been written into a chunk
    std::uint32_t count = 0;
  };
  struct IndexEntry {
    std::int64_t time_ns = 0;
    std::uint32_t offset = 0;  // of the message data record in the chunk's records
  };
  struct ChunkInfo {
    std::uint64_t position = 0;
    std::int64_t start_ns = 0, end_ns = 0;
    std::map<std::uint32_t, std::uint32_t> counts;  // connection -> messages in the chunk
  };

  void write_file_header(std::uint64_t index_pos);
  void append_connection_record(std::vector<std::uint8_t>& out, std::uint32_t id) const;
  void flush_chunk();
  void write_index();
  void put(const void* data, std::size_t n);
  void put(const std::vector<std::uint8_t>& bytes) { put(bytes.data(), bytes.size()); }
  std::uint64_t tell();
  [[noreturn]] void fail(const std::string& what) const;

  std::filesystem::path path_;
  Ros1BagWriterOptions options_;
  std::FILE* file_ = nullptr;
  std::vector<Connection> connections_;
  std::vector<ChunkInfo> chunks_;
  std::vector<std::uint8_t> chunk_;  // records of the chunk being filled
  std::map<std::uint32_t, std::vector<IndexEntry>> chunk_index_;
  std::int64_t chunk_start_ns_ = 0, last_time_ns_ = 0;
};

}  // namespace colrio::bag
