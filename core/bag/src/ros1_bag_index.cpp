#include "ros1_bag_index.hpp"

#include <algorithm>
#include <cstring>
#include <map>
#include <string>

#include "colrio/bag/ros1_bag.hpp"

namespace colrio::bag::ros1 {
namespace {

const std::string kMagic = "#ROSBAG V2.0\n";

struct Connection {
  std::uint32_t id = 0;
  std::string topic, type;
};

/// Checks the first line; refuses other versions with what to do about them.
void check_magic(BagFile& file) {
  std::vector<std::uint8_t> head;
  file.read(0, std::min<std::uint64_t>(file.size(), kMagic.size()), head);
  const std::string line(head.begin(), head.end());
  if (line == kMagic) return;
  if (kMagic.rfind(line, 0) == 0) {
    throw FormatError("file of " + std::to_string(file.size()) + " bytes is too short for a bag");
  }
  if (line.rfind("#ROSBAG V", 0) == 0) {
    const std::string version = line.substr(9, line.find('\n') - 9);
    throw FormatError("ROS bag format version " + version +
                      " is not supported, only 2.0; convert it with ROS 1's rosbag, e.g. "
                      "`rosbag filter old.bag new.bag True` writes a 2.0 copy");
  }
  throw FormatError("not a ROS 1 bag: the file does not start with \"#ROSBAG V2.0\"");
}

/// The bag header record: where the index is, and how many records it holds.
struct BagHeader {
  std::uint64_t index_pos = 0, end = 0;
  std::uint32_t conn_count = 0, chunk_count = 0;
};

BagHeader read_bag_header(BagFile& file) {
  const Record record = file.read_record(kMagic.size(), file.size());
  if (record.header.op() != kBagHeader) {
    throw FormatError("the first record is not a bag header (op " +
                      std::to_string(record.header.op()) + ")");
  }
  if (record.header.has("encryptor") && !record.header.str("encryptor").empty()) {
    throw FormatError("the bag is encrypted (" + record.header.str("encryptor") +
                      "); decrypt it with ROS 1's `rosbag decrypt` first");
  }
  BagHeader header{record.header.u64("index_pos"), record.end(), record.header.u32("conn_count"),
                   record.header.u32("chunk_count")};
  if (header.index_pos == 0) {
    throw FormatError("the bag has no index (index_pos 0: the recording was not closed); run "
                      "`rosbag reindex` on it first");
  }
  if (header.index_pos < header.end || header.index_pos > file.size()) {
    throw FormatError("index_pos " + std::to_string(header.index_pos) + " lies outside the " +
                      std::to_string(file.size()) + "-byte file (truncated?); `rosbag reindex` "
                      "may recover it");
  }
  return header;
}

Connection read_connection(BagFile& file, const Record& record, std::vector<std::uint8_t>& data) {
  file.read(record.data_begin, record.data_size, data);
  const RecordHeader fields(data.data(), data.size(),
                            "connection record data at offset " +
                                std::to_string(record.data_begin));
  return Connection{record.header.u32("conn"), record.header.str("topic"), fields.str("type")};
}

ChunkInfo read_chunk_info(BagFile& file, const Record& record, const BagHeader& header,
                          std::vector<std::uint8_t>& data) {
  const std::string where = "chunk info at offset " + std::to_string(record.data_begin);
  if (record.header.u32("ver") != 1) {
    throw FormatError(where + ": version " + std::to_string(record.header.u32("ver")) +
                      " is not 1");
  }
  ChunkInfo info{record.header.u64("chunk_pos"), record.header.time_ns("start_time"),
                 record.header.time_ns("end_time"), {}};
  const std::uint32_t count = record.header.u32("count");
  if (std::uint64_t{count} * 8 != record.data_size) {
    throw FormatError(where + ": " + std::to_string(count) + " connections need " +
                      std::to_string(std::uint64_t{count} * 8) + " bytes, the record has " +
                      std::to_string(record.data_size));
  }
  if (info.pos < header.end || info.pos >= header.index_pos || info.start_ns > info.end_ns) {
    throw FormatError(where + ": chunk position " + std::to_string(info.pos) +
                      " or time range is out of bounds");
  }
  file.read(record.data_begin, record.data_size, data);
  for (std::uint32_t i = 0; i < count; ++i) {
    std::uint32_t pair[2];
    std::memcpy(pair, data.data() + 8 * i, 8);
    info.counts.emplace_back(pair[0], pair[1]);
  }
  return info;
}

/// Gathers connections into topics: one per name, in order of lowest connection id.
void build_topics(std::vector<Connection> connections, BagIndex& index) {
  std::sort(connections.begin(), connections.end(),
            [](const Connection& a, const Connection& b) { return a.id < b.id; });
  std::map<std::string, const Connection*> first_of_topic;
  for (const Connection& c : connections) {
    if (index.topic_of_connection.count(c.id)) {
      throw FormatError("connection " + std::to_string(c.id) + " is listed twice in the index");
    }
    const auto type = ros2_type_name(c.type);
    if (!type) {
      throw FormatError("topic " + c.topic + ": connection " + std::to_string(c.id) +
                        " has type '" + c.type + "', not a 'package/Type' name");
    }
    auto [it, is_new] = first_of_topic.emplace(c.topic, &c);
    if (is_new) {
      index.topics.push_back(TopicInfo{c.topic, *type, Serialization::Ros1, 0});
    } else if (it->second->type != c.type) {
      throw FormatError("topic " + c.topic + " has connections of two types: " +
                        it->second->type + " (connection " + std::to_string(it->second->id) +
                        ") and " + c.type + " (connection " + std::to_string(c.id) + ")");
    }
    const auto topic = std::find_if(index.topics.begin(), index.topics.end(),
                                    [&](const TopicInfo& t) { return t.name == c.topic; });
    index.topic_of_connection[c.id] = static_cast<std::size_t>(topic - index.topics.begin());
  }
}

void count_messages(BagIndex& index) {
  for (const ChunkInfo& chunk : index.chunks) {
    for (const auto& [connection, count] : chunk.counts) {
      const auto it = index.topic_of_connection.find(connection);
      if (it == index.topic_of_connection.end()) {
        throw FormatError("chunk info at chunk offset " + std::to_string(chunk.pos) +
                          " counts messages of connection " + std::to_string(connection) +
                          ", which the index does not list");
      }
      index.topics[it->second].message_count += count;
    }
  }
}

}  // namespace

BagIndex read_bag_index(BagFile& file) {
  check_magic(file);
  const BagHeader header = read_bag_header(file);
  BagIndex index;
  index.index_pos = header.index_pos;
  std::vector<Connection> connections;
  std::vector<std::uint8_t> data;
  for (std::uint64_t pos = header.index_pos; pos < file.size();) {
    const Record record = file.read_record(pos, file.size());
    const std::uint8_t op = record.header.op();
    if (op == kConnection) {
      connections.push_back(read_connection(file, record, data));
    } else if (op == kChunkInfo) {
      index.chunks.push_back(read_chunk_info(file, record, header, data));
    } else {
      throw FormatError("record at offset " + std::to_string(pos) + " in the index has op " +
                        std::to_string(op) + ", not a connection or chunk info");
    }
    pos = record.end();
  }
  if (connections.size() != header.conn_count || index.chunks.size() != header.chunk_count) {
    throw FormatError("the index holds " + std::to_string(connections.size()) +
                      " connections and " + std::to_string(index.chunks.size()) +
                      " chunk infos, the bag header says " + std::to_string(header.conn_count) +
                      " and " + std::to_string(header.chunk_count) + " (truncated file?)");
  }
  build_topics(std::move(connections), index);
  count_messages(index);
  return index;
}

}  // namespace colrio::bag::ros1

namespace colrio::bag {

std::optional<std::string> ros2_type_name(const std::string& ros1_type) {
  const std::size_t slash = ros1_type.find('/');
  if (slash == std::string::npos || slash == 0 || slash + 1 == ros1_type.size() ||
      ros1_type.find('/', slash + 1) != std::string::npos) {
    return std::nullopt;
  }
  return ros1_type.substr(0, slash) + "/msg/" + ros1_type.substr(slash + 1);
}

}  // namespace colrio::bag
