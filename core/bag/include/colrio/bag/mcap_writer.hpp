#pragma once
// Writes an MCAP file (https://mcap.dev/spec) in the layout of rosbag2's MCAP storage, for
// Foxglove Studio and our reader: profile "ros2", chunked messages (zstd, lz4 or stored), each
// chunk followed by its message indexes; a Schema and a Channel record go into the chunk where the
// channel is first used. close() writes the summary: every Schema and Channel again, a chunk index
// per chunk, the statistics, the summary offsets and a footer. Every CRC the spec has is set.
//
// Messages are held in memory until their chunk reaches `chunk_size` bytes, then written at once,
// followed by a provisional end (DataEnd, a Footer without summary, the magic) that the next chunk
// overwrites. So a process killed mid-recording leaves a valid MCAP file without a summary that
// holds every complete chunk; readers scan such a file (ours, and @mcap/core's stream reader,
// which Foxglove falls back to). Only the open chunk, under `chunk_size` bytes of records, is
// lost. A write that fails (disk full) throws and puts the provisional end back after the last
// complete chunk, as far as the disk allows.
//
// Every error is a BagError naming the file; after one, every call throws again. Not thread-safe:
// writers on several threads need one lock around the calls.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>

namespace colrio::bag {

struct McapWriterOptions {
  /// Chunk compression: "zstd" (level 1, the mcap library's default), "lz4" (an LZ4 frame) or ""
  /// (stored). Anything else makes the constructor throw std::invalid_argument.
  std::string compression = "zstd";
  /// A chunk is written once its records (uncompressed) reach this many bytes; this is also at
  /// most what a killed process loses.
  std::uint64_t chunk_size = std::uint64_t{1} << 20;
  /// Replace an existing file; otherwise an existing file is an error.
  bool overwrite = false;
};

class McapWriter {
 public:
  /// Creates the file (its directory must exist) and writes its start: the magic and the Header
  /// (profile "ros2", library "colrio-dds").
  explicit McapWriter(const std::filesystem::path& path, McapWriterOptions options = {});
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;
  /// Closes the file if close() was not called; an error there is lost (core/bag does not log):
  /// call close() to see it.
  ~McapWriter();

  /// A schema: `name` the type ("nav_msgs/msg/Path"), `encoding` "ros2msg" for the ros2 profile,
  /// `data` the full definition (the .msg text and its dependencies, ros2_definitions.hpp). The
  /// same schema added again gets its first id back. Ids start at 1.
  std::uint16_t add_schema(const std::string& name, const std::string& encoding,
                           const std::string& data);

  /// A channel on `topic` with the messages of `schema` (0: no schema) serialised as
  /// `message_encoding`. `metadata` gets rosbag2's "offered_qos_profiles" key (empty) unless it
  /// has one: the ros2 profile requires it. Ids start at 1.
  std::uint16_t add_channel(std::uint16_t schema, const std::string& topic,
                            const std::string& message_encoding = "cdr",
                            const std::map<std::string, std::string>& metadata = {});

  /// One message on `channel`, logged (received) at `log_time_ns`, published at
  /// `publish_time_ns`. Times may come in any order (several robots); the chunk indexes hold the
  /// earliest and the latest. The message's sequence is its index on its channel.
  void write(std::uint16_t channel, std::uint64_t log_time_ns, std::uint64_t publish_time_ns,
             const std::uint8_t* data, std::size_t size);

  /// Writes the open chunk, the DataEnd record, the summary and the footer; closes the file.
  /// Idempotent.
  void close();

  const std::filesystem::path& path() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace colrio::bag
