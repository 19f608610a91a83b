// The MCAP BagReader: the catalog (from the summary, or a linear scan) gives the spans that hold
// messages, sorted by their earliest log_time. Reading loads a span only when no loaded message
// is earlier than its start, and always emits the earliest loaded message (ties: the span first in
// the file, then the record first in the span), so the stream is in log_time order with only the
// spans whose time ranges overlap in memory; usually just one chunk.
#include <algorithm>
#include <cstring>
#include <map>

#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/mcap.hpp"
#include "mcap_index.hpp"

namespace colrio::bag {
namespace {

using mcap::Catalog;
using mcap::RecordError;
using mcap::Span;

struct Entry {
  std::uint64_t log_time = 0;
  std::uint16_t channel = 0;
  std::size_t data_offset = 0, data_size = 0;  // within the span's records
};

// A span read back: its records in memory and its selected messages in log_time order.
struct LoadedSpan {
  std::vector<std::uint8_t> body, scratch;  // the record(s) as stored; decompressed records
  const std::uint8_t* records = nullptr;
  std::vector<Entry> entries;
  std::size_t next = 0;
  std::uint64_t file_offset = 0;

  const Entry& front() const { return entries[next]; }
  std::uint64_t bytes() const { return body.capacity() + scratch.capacity(); }
};

class McapReader final : public BagReader {
 public:
  McapReader(std::unique_ptr<mcap::Source> source, std::filesystem::path path,
             const McapOptions& options)
      : source_(std::move(source)), path_(std::move(path)), options_(options) {
    try {
      open();
    } catch (const RecordError& e) {
      throw BagError(path_.string(), e.what());
    }
  }

  const std::vector<TopicInfo>& topics() const override { return topics_; }
  const std::filesystem::path& path() const override { return path_; }
  std::int64_t start_time_ns() const override {
    return static_cast<std::int64_t>(catalog_.start_time);
  }
  std::int64_t end_time_ns() const override { return static_cast<std::int64_t>(catalog_.end_time); }

  void select(const std::vector<std::string>& topic_names) override;

  bool next(BagMessage& message) override {
    try {
      return next_message(message);
    } catch (const RecordError& e) {
      throw BagError(path_.string(), e.what());
    }
  }

 private:
  void open();
  void add_topic(const mcap::ChannelRecord& channel);
  bool next_message(BagMessage& message);
  LoadedSpan* earliest() const;
  void load_next_span();
  std::unique_ptr<LoadedSpan> load(const Span& span) const;
  std::size_t read_chunk(const Span& span, LoadedSpan& loaded) const;
  bool wanted(const Span& span) const;

  std::unique_ptr<mcap::Source> source_;
  std::filesystem::path path_;
  McapOptions options_;
  Catalog catalog_;
  std::vector<TopicInfo> topics_;
  std::map<std::uint16_t, std::size_t> channel_topic_;
  std::vector<bool> topic_selected_;
  std::vector<std::uint64_t> topic_next_index_;
  std::size_t next_span_ = 0;
  std::vector<std::unique_ptr<LoadedSpan>> live_;
  std::uint64_t live_bytes_ = 0;
  bool started_ = false;
};

void McapReader::open() {
  const mcap::FileLayout layout = mcap::read_layout(*source_, options_);
  std::optional<Catalog> summary;
  if (options_.use_summary) summary = mcap::read_summary(*source_, layout, options_);
  catalog_ = summary ? std::move(*summary) : mcap::scan_data_section(*source_, layout, options_);
  std::stable_sort(catalog_.spans.begin(), catalog_.spans.end(), [](const Span& a, const Span& b) {
    return a.start_time != b.start_time ? a.start_time < b.start_time : a.offset < b.offset;
  });
  for (const auto& [id, channel] : catalog_.channels) add_topic(channel);
  topic_selected_.assign(topics_.size(), true);
  topic_next_index_.assign(topics_.size(), 0);
}

// Channels in id order; channels of one topic name (several publishers) are one topic.
void McapReader::add_topic(const mcap::ChannelRecord& channel) {
  const std::string& topic = channel.topic;
  Serialization serialization = Serialization::Cdr;
  if (channel.message_encoding == "ros1") {
    serialization = Serialization::Ros1;
  } else if (channel.message_encoding != "cdr") {
    throw BagError(path_.string(),
                   "message encoding \"" + channel.message_encoding +
                       "\" is not supported (only cdr and ros1)",
                   topic);
  }
  std::string type;  // schema id 0: the channel has no schema
  if (channel.schema_id != 0) {
    const auto schema = catalog_.schemas.find(channel.schema_id);
    if (schema == catalog_.schemas.end()) {
      throw BagError(path_.string(),
                     "channel " + std::to_string(channel.id) + " refers to schema " +
                         std::to_string(channel.schema_id) + ", which the file does not declare",
                     topic);
    }
    type = schema->second.name;
  }
  long index = find_topic(topic);
  if (index < 0) {
    topics_.push_back(TopicInfo{topic, type, serialization, 0});
    index = static_cast<long>(topics_.size()) - 1;
  } else if (topics_[index].type != type || topics_[index].serialization != serialization) {
    throw BagError(path_.string(),
                   "channel " + std::to_string(channel.id) +
                       " has another type or encoding than the topic's other channels",
                   topic);
  }
  channel_topic_[channel.id] = static_cast<std::size_t>(index);
  const auto count = catalog_.message_counts.find(channel.id);
  if (count != catalog_.message_counts.end()) topics_[index].message_count += count->second;
}

void McapReader::select(const std::vector<std::string>& topic_names) {
  if (started_) throw BagError(path_.string(), "select() must come before the first next()");
  std::vector<bool> chosen(topics_.size(), topic_names.empty());
  for (const auto& name : topic_names) {
    const long index = find_topic(name);
    if (index < 0) throw BagError(path_.string(), "the file has no topic " + name);
    chosen[static_cast<std::size_t>(index)] = true;
  }
  topic_selected_ = std::move(chosen);
}

bool McapReader::next_message(BagMessage& message) {
  started_ = true;
  LoadedSpan* top = earliest();
  // Load every span that may hold a message earlier than (or as early as) the earliest loaded one.
  while (next_span_ < catalog_.spans.size() &&
         (top == nullptr || catalog_.spans[next_span_].start_time <= top->front().log_time)) {
    load_next_span();
    top = earliest();
  }
  if (top == nullptr) return false;
  const Entry& entry = top->front();
  message.topic = channel_topic_.at(entry.channel);
  message.receive_time_ns = static_cast<std::int64_t>(entry.log_time);
  message.index = topic_next_index_[message.topic]++;
  const std::uint8_t* data = top->records + entry.data_offset;
  message.data.assign(data, data + entry.data_size);
  if (++top->next == top->entries.size()) {
    live_bytes_ -= top->bytes();
    live_.erase(
        std::find_if(live_.begin(), live_.end(), [&](const auto& p) { return p.get() == top; }));
  }
  return true;
}

LoadedSpan* McapReader::earliest() const {
  LoadedSpan* best = nullptr;
  for (const auto& span : live_) {
    if (best == nullptr || span->front().log_time < best->front().log_time ||
        (span->front().log_time == best->front().log_time &&
         span->file_offset < best->file_offset)) {
      best = span.get();
    }
  }
  return best;
}

// A span with none of the selected channels is passed over unread (an empty channel list means
// the summary did not say which channels it holds).
bool McapReader::wanted(const Span& span) const {
  if (span.channels.empty()) return true;
  return std::any_of(span.channels.begin(), span.channels.end(), [&](std::uint16_t id) {
    const auto topic = channel_topic_.find(id);
    return topic == channel_topic_.end() ||
           topic_selected_[topic->second];  // unknown: load, and fail there
  });
}

void McapReader::load_next_span() {
  const Span& span = catalog_.spans[next_span_++];
  if (!wanted(span)) return;
  std::unique_ptr<LoadedSpan> loaded;
  try {
    loaded = load(span);
  } catch (const RecordError& e) {
    throw RecordError(mcap::at_offset(span.offset, e.what()));
  }
  if (loaded->entries.empty()) return;
  if (live_bytes_ + loaded->bytes() > options_.max_memory_bytes) {
    throw RecordError(
        mcap::at_offset(span.offset, "the chunks overlapping in time here need more than " +
                                         std::to_string(options_.max_memory_bytes) +
                                         " bytes at once (McapOptions::max_memory_bytes)"));
  }
  live_bytes_ += loaded->bytes();
  live_.push_back(std::move(loaded));
}

std::unique_ptr<LoadedSpan> McapReader::load(const Span& span) const {
  auto loaded = std::make_unique<LoadedSpan>();
  loaded->file_offset = span.offset;
  std::size_t size = 0;
  if (span.chunk) {
    size = read_chunk(span, *loaded);
  } else {  // a run of loose messages, checked by the linear scan that found it
    loaded->body.resize(static_cast<std::size_t>(span.length));
    source_->read(span.offset, loaded->body.data(), loaded->body.size());
    loaded->records = loaded->body.data();
    size = loaded->body.size();
  }
  mcap::for_each_chunk_record(loaded->records, size, [&](const mcap::RecordView& record) {
    if (record.opcode != static_cast<std::uint8_t>(mcap::Opcode::Message)) return;
    const mcap::MessageRecord message = mcap::parse_message(record.body, record.size);
    const auto topic = channel_topic_.find(message.channel_id);
    if (topic == channel_topic_.end()) {
      throw RecordError("a message on channel " + std::to_string(message.channel_id) +
                        ", which the file does not declare");
    }
    if (message.log_time < span.start_time) {
      throw RecordError(
          "a message at log_time " + std::to_string(message.log_time) +
          " is earlier than the chunk's indexed start " + std::to_string(span.start_time) +
          ": the summary is wrong (McapOptions::use_summary = false reads without it)");
    }
    if (!topic_selected_[topic->second]) return;
    const auto offset =
        static_cast<std::size_t>(record.body - loaded->records) + message.data_offset;
    loaded->entries.push_back(
        Entry{message.log_time, message.channel_id, offset, message.data_size});
  });
  // Writers store a chunk's messages in log_time order; the spec does not require it.
  const auto by_time = [](const Entry& a, const Entry& b) { return a.log_time < b.log_time; };
  if (!std::is_sorted(loaded->entries.begin(), loaded->entries.end(), by_time)) {
    std::stable_sort(loaded->entries.begin(), loaded->entries.end(), by_time);
  }
  return loaded;
}

// Reads the Chunk record a span names and its records; returns their size.
std::size_t McapReader::read_chunk(const Span& span, LoadedSpan& loaded) const {
  std::uint8_t header[mcap::kRecordHeaderSize];
  source_->read(span.offset, header, sizeof(header));
  std::uint64_t length;
  std::memcpy(&length, header + 1, sizeof(length));
  if (header[0] != static_cast<std::uint8_t>(mcap::Opcode::Chunk) ||
      length != span.length - mcap::kRecordHeaderSize) {
    throw RecordError("expected a Chunk record of " + std::to_string(span.length) +
                      " bytes, found a " + mcap::opcode_name(header[0]) + " record of length " +
                      std::to_string(length) + " (a wrong chunk index)");
  }
  if (length > options_.max_memory_bytes) {
    throw RecordError("a Chunk record of " + std::to_string(length) + " bytes is larger than " +
                      std::to_string(options_.max_memory_bytes) +
                      " (McapOptions::max_memory_bytes)");
  }
  loaded.body.resize(static_cast<std::size_t>(length));
  source_->read(span.offset + mcap::kRecordHeaderSize, loaded.body.data(), loaded.body.size());
  const mcap::ChunkRecords records = mcap::chunk_records(loaded.body, options_, loaded.scratch);
  loaded.records = records.data;
  if (records.in_scratch) std::vector<std::uint8_t>().swap(loaded.body);  // the compressed copy
  return records.size;
}

}  // namespace

std::unique_ptr<BagReader> open_mcap(const std::filesystem::path& path,
                                     const McapOptions& options) {
  std::unique_ptr<mcap::Source> source;
  try {
    source = mcap::open_file_source(path.string());
  } catch (const RecordError& e) {
    throw BagError(path.string(), e.what());
  }
  return std::make_unique<McapReader>(std::move(source), path, options);
}

std::unique_ptr<BagReader> open_mcap_bytes(std::vector<std::uint8_t> bytes, const std::string& name,
                                           const McapOptions& options) {
  return std::make_unique<McapReader>(mcap::memory_source(std::move(bytes)), name, options);
}

}  // namespace colrio::bag
