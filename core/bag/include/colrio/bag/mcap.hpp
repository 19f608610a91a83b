#pragma once
// MCAP files as rosbag2 writes them (profile ros2, cdr messages; ros1 messages too): chunks
// uncompressed, lz4 or zstd. With a summary section the chunk indexes drive the reading (chunks
// taken in message-time order, overlapping chunks merged); without one, or with a damaged one, a
// linear scan of the records. CRCs are checked where the writer set them.
//
// Topics are the channels in channel id order (channels sharing a topic name are one topic); a
// topic's type is its schema's name. A channel whose message encoding is neither "cdr" nor "ros1"
// makes open fail with a BagError naming the encoding. message_count comes from the Statistics
// record of the summary (0 when it has none); a linear scan counts the messages exactly.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "colrio/bag/bag_reader.hpp"

namespace colrio::bag {

struct McapOptions {
  /// Read through the summary's chunk indexes when the file has a sound summary; false scans the
  /// data section instead, as for a file without one.
  bool use_summary = true;
  /// The most bytes of records the reader holds at once: one record read whole, one decompressed
  /// chunk, or all the chunks whose time ranges overlap. A record or chunk beyond it is refused
  /// with a BagError rather than allocated (a corrupt length would otherwise ask for gigabytes).
  std::uint64_t max_memory_bytes = std::uint64_t{1} << 30;
};

std::unique_ptr<BagReader> open_mcap(const std::filesystem::path& path,
                                     const McapOptions& options = {});

/// The same over a file's bytes already in memory (tests, the fuzzer); `name` stands for the
/// file in path() and in errors.
std::unique_ptr<BagReader> open_mcap_bytes(std::vector<std::uint8_t> bytes, const std::string& name,
                                           const McapOptions& options = {});

}  // namespace colrio::bag
