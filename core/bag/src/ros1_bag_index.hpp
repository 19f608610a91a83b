#pragma once
// The index of a ROS 1 bag (private to the ROS 1 reader): the magic line, the bag header record,
// and at index_pos the connection records and chunk info records. Read once at open; the chunks
// themselves are read later, one at a time.
#include <cstdint>
#include <unordered_map>
#include <utility>
#include <vector>

#include "colrio/bag/bag_reader.hpp"
#include "ros1_bag_format.hpp"

namespace colrio::bag::ros1 {

struct ChunkInfo {
  std::uint64_t pos = 0;  ///< file offset of the chunk record
  std::int64_t start_ns = 0, end_ns = 0;  ///< earliest and latest message time in the chunk
  std::vector<std::pair<std::uint32_t, std::uint32_t>> counts;  ///< (connection id, messages)
};

struct BagIndex {
  std::uint64_t index_pos = 0;  ///< where the chunk section ends and the index begins
  std::vector<TopicInfo> topics;  ///< in order of each topic's lowest connection id
  std::unordered_map<std::uint32_t, std::size_t> topic_of_connection;
  std::vector<ChunkInfo> chunks;  ///< in file order
};

/// Reads and checks the magic, bag header and index; throws FormatError. A bag without an index
/// (index_pos 0) or in another format version is refused with a message saying what to do.
BagIndex read_bag_index(BagFile& file);

}  // namespace colrio::bag::ros1
