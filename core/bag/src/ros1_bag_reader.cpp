// ROS 1 bag reader: the index says which chunks exist and the time range of each; chunks are
// loaded one at a time, in order of their start time, and merged. A chunk is loaded only once the
// merge reaches its start time, so memory holds just the chunks whose time ranges overlap the
// current time (one or two for a recorded bag), never the whole bag.
#include <algorithm>
#include <unordered_map>

#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/ros1_bag.hpp"
#include "ros1_bag_format.hpp"
#include "ros1_bag_index.hpp"

namespace colrio::bag {
namespace {

using ros1::ChunkInfo;
using ros1::FormatError;

/// One message record in a loaded chunk.
struct Entry {
  std::int64_t time_ns = 0;
  std::size_t data_begin = 0;
  std::uint32_t data_size = 0;
  std::size_t topic = 0;
};

/// A decompressed chunk and its selected messages in time order (ties in record order).
struct LoadedChunk {
  std::uint64_t pos = 0;
  std::vector<std::uint8_t> data;
  std::vector<Entry> entries;
  std::size_t cursor = 0;
  std::int64_t time() const { return entries[cursor].time_ns; }
};

/// Orders the merge heap: the chunk whose next message comes first on top; equal times in file
/// order (the storage order the interface promises for ties).
bool comes_later(const std::unique_ptr<LoadedChunk>& a, const std::unique_ptr<LoadedChunk>& b) {
  return a->time() != b->time() ? a->time() > b->time() : a->pos > b->pos;
}

class Ros1BagReader final : public BagReader {
 public:
  explicit Ros1BagReader(const std::filesystem::path& path)
      : path_(path), file_(path.string()), index_(ros1::read_bag_index(file_)),
        selected_(index_.topics.size(), true), emitted_(index_.topics.size(), 0) {}

  const std::vector<TopicInfo>& topics() const override { return index_.topics; }
  const std::filesystem::path& path() const override { return path_; }

  std::int64_t start_time_ns() const override {
    std::int64_t t = index_.chunks.empty() ? 0 : index_.chunks.front().start_ns;
    for (const ChunkInfo& c : index_.chunks) t = std::min(t, c.start_ns);
    return t;
  }
  std::int64_t end_time_ns() const override {
    std::int64_t t = 0;
    for (const ChunkInfo& c : index_.chunks) t = std::max(t, c.end_ns);
    return t;
  }

  void select(const std::vector<std::string>& topic_names) override;
  bool next(BagMessage& message) override;

 private:
  void plan();
  void activate_due_chunks();
  std::unique_ptr<LoadedChunk> load_chunk(const ChunkInfo& info);
  void index_chunk(const ChunkInfo& info, LoadedChunk& chunk) const;

  std::filesystem::path path_;
  ros1::BagFile file_;
  ros1::BagIndex index_;
  std::vector<bool> selected_;          // per topic
  std::vector<std::uint64_t> emitted_;  // per topic: messages given so far, the next one's index
  bool started_ = false;
  std::vector<std::size_t> pending_;    // chunks with selected messages, by (start time, position)
  std::size_t next_pending_ = 0;
  std::vector<std::unique_ptr<LoadedChunk>> active_;  // the merge heap
  std::vector<std::uint8_t> compressed_, spare_;      // reused buffers
};

void Ros1BagReader::select(const std::vector<std::string>& topic_names) {
  if (started_) throw BagError(path_.string(), "select() called after next()");
  std::fill(selected_.begin(), selected_.end(), topic_names.empty());
  for (const std::string& name : topic_names) {
    const long topic = find_topic(name);
    if (topic < 0) throw BagError(path_.string(), "select: the bag has no topic " + name);
    selected_[static_cast<std::size_t>(topic)] = true;
  }
}

/// Lists the chunks holding selected messages, in the order the merge needs them.
void Ros1BagReader::plan() {
  for (std::size_t i = 0; i < index_.chunks.size(); ++i) {
    for (const auto& [connection, count] : index_.chunks[i].counts) {
      if (count > 0 && selected_[index_.topic_of_connection.at(connection)]) {
        pending_.push_back(i);
        break;
      }
    }
  }
  std::sort(pending_.begin(), pending_.end(), [this](std::size_t a, std::size_t b) {
    const ChunkInfo &x = index_.chunks[a], &y = index_.chunks[b];
    return x.start_ns != y.start_ns ? x.start_ns < y.start_ns : x.pos < y.pos;
  });
}

bool Ros1BagReader::next(BagMessage& message) {
  if (!started_) {
    started_ = true;
    plan();
  }
  try {
    activate_due_chunks();
  } catch (const FormatError& e) {
    throw BagError(path_.string(), e.what());
  }
  if (active_.empty()) return false;
  std::pop_heap(active_.begin(), active_.end(), comes_later);
  LoadedChunk& chunk = *active_.back();
  const Entry& entry = chunk.entries[chunk.cursor++];
  message.topic = entry.topic;
  message.receive_time_ns = entry.time_ns;
  message.index = emitted_[entry.topic]++;
  const std::uint8_t* body = chunk.data.data() + entry.data_begin;
  message.data.assign(body, body + entry.data_size);
  if (chunk.cursor < chunk.entries.size()) {
    std::push_heap(active_.begin(), active_.end(), comes_later);
  } else {
    spare_.swap(chunk.data);  // keep the biggest buffer seen for the next chunk
    active_.pop_back();
  }
  return true;
}

/// Loads every pending chunk that may hold a message before (or tied with) the earliest loaded one.
void Ros1BagReader::activate_due_chunks() {
  while (next_pending_ < pending_.size()) {
    const ChunkInfo& info = index_.chunks[pending_[next_pending_]];
    if (!active_.empty() && info.start_ns > active_.front()->time()) return;
    ++next_pending_;
    auto chunk = load_chunk(info);
    if (chunk->entries.empty()) continue;
    active_.push_back(std::move(chunk));
    std::push_heap(active_.begin(), active_.end(), comes_later);
  }
}

std::unique_ptr<LoadedChunk> Ros1BagReader::load_chunk(const ChunkInfo& info) {
  const std::string where = "chunk at offset " + std::to_string(info.pos) + ": ";
  auto chunk = std::make_unique<LoadedChunk>();
  chunk->pos = info.pos;
  chunk->data.swap(spare_);
  try {
    const ros1::Record record = file_.read_record(info.pos, index_.index_pos);
    if (record.header.op() != ros1::kChunk) {
      throw FormatError("the record there is not a chunk (op " +
                        std::to_string(record.header.op()) + ")");
    }
    file_.read(record.data_begin, record.data_size, compressed_);
    ros1::decompress_chunk(record.header.str("compression"), compressed_,
                           record.header.u32("size"), chunk->data);
    index_chunk(info, *chunk);
  } catch (const FormatError& e) {
    throw FormatError(where + e.what());
  }
  return chunk;
}

/// Lists the chunk's message records, checking them against the chunk info: the same connections
/// and counts, and times inside its range (which the merge relies on).
void Ros1BagReader::index_chunk(const ChunkInfo& info, LoadedChunk& chunk) const {
  std::unordered_map<std::uint32_t, std::uint64_t> counts;
  for (std::size_t offset = 0; offset < chunk.data.size();) {
    const ros1::Record record = ros1::parse_record(chunk.data, offset);
    const std::uint8_t op = record.header.op();
    if (op == ros1::kMessageData) {
      const std::uint32_t connection = record.header.u32("conn");
      const std::int64_t time = record.header.time_ns("time");
      const auto topic = index_.topic_of_connection.find(connection);
      if (topic == index_.topic_of_connection.end()) {
        throw FormatError("message record at " + std::to_string(offset) +
                          " is on connection " + std::to_string(connection) +
                          ", which the index does not list");
      }
      if (time < info.start_ns || time > info.end_ns) {
        throw FormatError("message record at " + std::to_string(offset) +
                          " has a time outside the chunk info's range");
      }
      ++counts[connection];
      if (selected_[topic->second]) {
        chunk.entries.push_back(Entry{time, record.data_begin, record.data_size, topic->second});
      }
    } else if (op != ros1::kConnection) {  // connection records repeat inside chunks
      throw FormatError("record at " + std::to_string(offset) + " has op " +
                        std::to_string(op) + ", not a message or connection");
    }
    offset = record.end();
  }
  std::size_t listed = 0;
  for (const auto& [connection, count] : info.counts) {
    if (count == 0) continue;
    ++listed;
    const auto it = counts.find(connection);
    if (it == counts.end() || it->second != count) {
      throw FormatError("holds " + std::to_string(it == counts.end() ? 0 : it->second) +
                        " messages of connection " + std::to_string(connection) +
                        ", its chunk info says " + std::to_string(count));
    }
  }
  if (listed != counts.size()) throw FormatError("holds messages its chunk info does not count");
  std::stable_sort(chunk.entries.begin(), chunk.entries.end(),
                   [](const Entry& a, const Entry& b) { return a.time_ns < b.time_ns; });
}

}  // namespace

std::unique_ptr<BagReader> open_ros1_bag(const std::filesystem::path& path) {
  try {
    return std::make_unique<Ros1BagReader>(path);
  } catch (const FormatError& e) {
    throw BagError(path.string(), e.what());
  }
}

}  // namespace colrio::bag
