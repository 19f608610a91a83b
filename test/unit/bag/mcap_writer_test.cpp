// The MCAP writer: what it writes read back by our reader through the summary and by a linear
// scan; its records checked one by one against the spec (chunks and their CRCs, message indexes,
// chunk indexes, statistics, summary offsets, the DataEnd and summary CRCs); a copy of the
// s3e_layout reference bag; the file as it stands after every chunk, after a SIGKILL and after a
// write that fails; and bad calls.
#include "colrio/bag/mcap_writer.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/mcap.hpp"
#include "colrio/bag/mcap_records.hpp"
#include "colrio/io/dataset.hpp"

namespace colrio::bag {
namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<std::uint8_t>;

const char* const kCompressions[] = {"zstd", "lz4", ""};

Bytes read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// A scratch directory of this test process, removed at the end.
class TempDir {
 public:
  TempDir()
      : path_(fs::temp_directory_path() /
              ("colrio_mcap_writer_test_" + std::to_string(::getpid()) + "_" +
               ::testing::UnitTest::GetInstance()->current_test_info()->name())) {
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  fs::path operator/(const std::string& name) const { return path_ / name; }

 private:
  fs::path path_;
};

template <class F>
void expect_bag_error(F&& run, const std::string& file, const std::string& needle) {
  try {
    run();
    ADD_FAILURE() << "no BagError; expected one about: " << needle;
  } catch (const BagError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(file), std::string::npos) << what;
    EXPECT_NE(what.find(needle), std::string::npos) << what;
  }
}

// ---- A recording: schemas, channels, and messages from two robots whose clocks interleave.

struct SchemaDef {
  std::string name, encoding, data;
};
struct ChannelDef {
  std::uint16_t schema;
  std::string topic;
  std::map<std::string, std::string> metadata;
};
struct Written {
  std::uint16_t channel;
  std::uint64_t log_time, publish_time;
  Bytes data;
};
struct Recording {
  std::vector<SchemaDef> schemas;
  std::vector<ChannelDef> channels;
  std::vector<Written> messages;
};

// Log times step 1 ms with up to +-40 ms of jitter, so they are out of order; every 50th repeats
// the one before it; sizes from 0 to 600 bytes, and one of 10 kB (more than the tests' chunks).
Recording make_recording(std::size_t count) {
  Recording r;
  r.schemas = {
      {"sensor_msgs/msg/Imu", "ros2msg",
       "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\n"
       "================================================================================\n"
       "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"},
      {"nav_msgs/msg/Odometry", "ros2msg", "std_msgs/Header header\nstring child_frame_id\n"},
      {"std_msgs/msg/String", "ros2msg", "string data\n"}};
  r.channels = {{1, "/Alpha/imu", {}},
                {1, "/Bob/imu", {}},
                {2, "/Alpha/odom", {{"offered_qos_profiles", "- history: 3\n  depth: 0\n"}}},
                {2, "/Bob/odom", {}},
                {3, "/chatter", {{"note", "kept as given"}}}};
  std::mt19937_64 rng(20240611);
  const std::uint64_t base = 1'700'000'000'000'000'000;
  for (std::size_t i = 0; i < count; ++i) {
    Written m;
    m.channel = static_cast<std::uint16_t>(1 + rng() % r.channels.size());
    m.log_time = base + i * 1'000'000 + rng() % 80'000'000 - 40'000'000;
    if (i % 50 == 49) m.log_time = r.messages.back().log_time;
    m.publish_time = m.log_time - rng() % 1000;
    const std::size_t size = i == 123 ? 10'000 : i % 97 == 0 ? 0 : rng() % 601;
    for (std::size_t k = 0; k < size; ++k) m.data.push_back(static_cast<std::uint8_t>(rng()));
    r.messages.push_back(std::move(m));
  }
  return r;
}

void declare(McapWriter& writer, const Recording& r) {
  for (std::size_t i = 0; i < r.schemas.size(); ++i) {
    const SchemaDef& s = r.schemas[i];
    ASSERT_EQ(writer.add_schema(s.name, s.encoding, s.data), i + 1);
  }
  for (std::size_t i = 0; i < r.channels.size(); ++i) {
    const ChannelDef& c = r.channels[i];
    ASSERT_EQ(writer.add_channel(c.schema, c.topic, "cdr", c.metadata), i + 1);
  }
}

void write_message(McapWriter& writer, const Written& m) {
  writer.write(m.channel, m.log_time, m.publish_time, m.data.data(), m.data.size());
}

void write_file(const fs::path& path, const McapWriterOptions& options, const Recording& r) {
  McapWriter writer(path, options);
  declare(writer, r);
  for (const Written& m : r.messages) write_message(writer, m);
  writer.close();
}

McapWriterOptions small_chunks(const std::string& compression) {
  McapWriterOptions options;
  options.compression = compression;
  options.chunk_size = 4096;
  return options;
}

// ---- What a reader gives back.

struct Got {
  std::string topic;
  std::int64_t time = 0;
  Bytes data;
  bool operator==(const Got& o) const {
    return topic == o.topic && time == o.time && data == o.data;
  }
};

std::vector<Got> read_stream(BagReader& reader) {
  std::vector<Got> all;
  BagMessage message;
  while (reader.next(message)) {
    all.push_back(Got{reader.topics()[message.topic].name, message.receive_time_ns, message.data});
  }
  return all;
}

// The first `count` messages as a reader gives them: by log_time, ties in the order written.
std::vector<Got> expected_stream(const Recording& r, std::size_t count) {
  std::vector<Written> sorted(r.messages.begin(), r.messages.begin() + static_cast<long>(count));
  std::stable_sort(sorted.begin(), sorted.end(),
                   [](const Written& a, const Written& b) { return a.log_time < b.log_time; });
  std::vector<Got> all;
  for (const Written& m : sorted) {
    all.push_back(
        Got{r.channels[m.channel - 1].topic, static_cast<std::int64_t>(m.log_time), m.data});
  }
  return all;
}

void expect_same_stream(const std::vector<Got>& got, const std::vector<Got>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    ASSERT_TRUE(got[i] == want[i])
        << "message " << i << ": " << got[i].topic << " at " << got[i].time << ", expected "
        << want[i].topic << " at " << want[i].time;
  }
}

// ---- The file record by record (the fields mcap_records.hpp does not keep are read here).

class Fields {
 public:
  Fields(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  template <class T>
  T get() {
    if (sizeof(T) > size_ - pos_) throw std::runtime_error("a field runs past the record");
    T value;
    std::memcpy(&value, data_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    return value;
  }
  std::string string() {
    const auto n = get<std::uint32_t>();
    if (n > size_ - pos_) throw std::runtime_error("a string runs past the record");
    std::string text(reinterpret_cast<const char*>(data_ + pos_), n);
    pos_ += n;
    return text;
  }
  bool done() const { return pos_ == size_; }

 private:
  const std::uint8_t* data_;
  std::size_t size_, pos_ = 0;
};

struct Record {
  std::uint8_t opcode;
  std::uint64_t offset;  ///< in the file
  const std::uint8_t* body;
  std::size_t size;
  Fields fields() const { return Fields(body, size); }
};

std::vector<Record> records_of(const Bytes& file) {
  const std::size_t magic = mcap::kMagicSize;
  EXPECT_GE(file.size(), 2 * magic);
  EXPECT_TRUE(std::equal(file.begin(), file.begin() + magic, mcap::kMagic));
  EXPECT_TRUE(std::equal(file.end() - magic, file.end(), mcap::kMagic));
  mcap::RecordCursor cursor(file.data() + magic, file.size() - 2 * magic);
  std::vector<Record> records;
  for (mcap::RecordView view; cursor.next(view);) {
    records.push_back(Record{view.opcode, view.offset + magic, view.body, view.size});
  }
  return records;
}

bool is(const Record& record, mcap::Opcode opcode) {
  return record.opcode == static_cast<std::uint8_t>(opcode);
}

std::map<std::string, std::string> channel_metadata(const Record& channel) {
  Fields f = channel.fields();
  f.get<std::uint16_t>();
  f.get<std::uint16_t>();
  f.string();
  f.string();
  f.get<std::uint32_t>();  // the map's byte length
  std::map<std::string, std::string> metadata;
  while (!f.done()) {
    std::string key = f.string();
    metadata[key] = f.string();
  }
  return metadata;
}

std::string schema_data(const Record& schema) {
  Fields f = schema.fields();
  f.get<std::uint16_t>();
  f.string();
  f.string();
  return f.string();
}

// A chunk of the data section, its records decompressed, and the MessageIndex records after it.
struct SeenChunk {
  std::uint64_t offset = 0, length = 0;
  mcap::ChunkRecord header;
  Bytes records;
  std::map<std::uint16_t, std::uint64_t> message_index_offsets;
  std::uint64_t message_index_length = 0;
};

struct SeenData {
  std::vector<SeenChunk> chunks;
  std::vector<Written> messages;         ///< in file order
  std::vector<std::uint32_t> sequences;  ///< of each message
  std::uint64_t data_end_offset = 0;     ///< of the DataEnd record
  std::uint32_t data_section_crc = 0;
};

// Checks a chunk's CRC and that every message's channel, and that channel's schema, were declared
// before it; appends its messages to `seen`.
SeenChunk check_chunk(const Record& record, SeenData& seen, std::set<std::uint16_t>& schemas,
                      std::set<std::uint16_t>& channels) {
  SeenChunk chunk;
  chunk.offset = record.offset;
  chunk.length = mcap::kRecordHeaderSize + record.size;
  chunk.header = mcap::parse_chunk(record.body, record.size);
  mcap::decompress_chunk(chunk.header.compression, record.body + chunk.header.records_offset,
                         chunk.header.records_size, chunk.header.uncompressed_size, chunk.records);
  EXPECT_EQ(io::crc32(chunk.records.data(), chunk.records.size()), chunk.header.uncompressed_crc);
  std::uint64_t start = ~std::uint64_t{0}, end = 0;
  mcap::RecordCursor cursor(chunk.records.data(), chunk.records.size());
  for (mcap::RecordView view; cursor.next(view);) {
    if (view.opcode == static_cast<std::uint8_t>(mcap::Opcode::Schema)) {
      schemas.insert(mcap::parse_schema(view.body, view.size).id);
    } else if (view.opcode == static_cast<std::uint8_t>(mcap::Opcode::Channel)) {
      const auto channel = mcap::parse_channel(view.body, view.size);
      EXPECT_TRUE(schemas.count(channel.schema_id)) << "channel before its schema";
      channels.insert(channel.id);
    } else {
      EXPECT_EQ(view.opcode, static_cast<std::uint8_t>(mcap::Opcode::Message));
      const auto m = mcap::parse_message(view.body, view.size);
      EXPECT_TRUE(channels.count(m.channel_id)) << "message before its channel";
      const std::uint8_t* data = view.body + m.data_offset;
      seen.messages.push_back(
          Written{m.channel_id, m.log_time, m.publish_time, Bytes(data, data + m.data_size)});
      seen.sequences.push_back(m.sequence);
      start = std::min(start, m.log_time);
      end = std::max(end, m.log_time);
    }
  }
  EXPECT_EQ(chunk.header.message_start_time, start);
  EXPECT_EQ(chunk.header.message_end_time, end);
  return chunk;
}

// A MessageIndex record after `chunk`: its entries in log_time order, each at a Message record of
// its channel with that log_time, one per message of the channel in the chunk.
void check_message_index(const Record& record, SeenChunk& chunk) {
  Fields f = record.fields();
  const auto channel = f.get<std::uint16_t>();
  EXPECT_EQ(chunk.message_index_offsets.count(channel), 0u) << "two indexes for one channel";
  chunk.message_index_offsets[channel] = record.offset;
  chunk.message_index_length += mcap::kRecordHeaderSize + record.size;
  EXPECT_EQ(f.get<std::uint32_t>() % 16, 0u);
  std::uint64_t previous = 0, entries = 0;
  while (!f.done()) {
    const auto log_time = f.get<std::uint64_t>();
    const auto offset = f.get<std::uint64_t>();
    EXPECT_LE(previous, log_time) << "index entries out of log_time order";
    previous = log_time;
    ++entries;
    ASSERT_LT(offset + mcap::kRecordHeaderSize + mcap::kMessageFixedSize, chunk.records.size() + 1);
    ASSERT_EQ(chunk.records[offset], static_cast<std::uint8_t>(mcap::Opcode::Message));
    std::uint64_t length;
    std::memcpy(&length, &chunk.records[offset + 1], sizeof(length));
    const auto m = mcap::parse_message(&chunk.records[offset + mcap::kRecordHeaderSize], length);
    EXPECT_EQ(m.channel_id, channel);
    EXPECT_EQ(m.log_time, log_time);
  }
  std::uint64_t in_chunk = 0;
  mcap::RecordCursor cursor(chunk.records.data(), chunk.records.size());
  for (mcap::RecordView view; cursor.next(view);) {
    if (view.opcode == static_cast<std::uint8_t>(mcap::Opcode::Message) &&
        mcap::parse_message(view.body, view.size).channel_id == channel) {
      ++in_chunk;
    }
  }
  EXPECT_EQ(entries, in_chunk);
}

// The data section: Header, then chunks each followed by its message indexes, then DataEnd.
// Returns the index of the DataEnd record in `records`.
std::size_t check_data_section(const Bytes& file, const std::vector<Record>& records,
                               SeenData& seen) {
  EXPECT_TRUE(is(records.at(0), mcap::Opcode::Header));
  const auto header = mcap::parse_header(records[0].body, records[0].size);
  EXPECT_EQ(header.profile, "ros2");
  EXPECT_EQ(header.library, "colrio-dds");
  std::set<std::uint16_t> schemas{0}, channels;
  std::size_t i = 1;
  for (; i < records.size() && !is(records[i], mcap::Opcode::DataEnd); ++i) {
    if (is(records[i], mcap::Opcode::Chunk)) {
      seen.chunks.push_back(check_chunk(records[i], seen, schemas, channels));
    } else {
      EXPECT_TRUE(is(records[i], mcap::Opcode::MessageIndex)) << int(records[i].opcode);
      EXPECT_FALSE(seen.chunks.empty()) << "a message index before any chunk";
      if (!seen.chunks.empty()) check_message_index(records[i], seen.chunks.back());
    }
  }
  EXPECT_LT(i, records.size()) << "no DataEnd record";
  if (i == records.size()) return i;
  seen.data_end_offset = records[i].offset;
  seen.data_section_crc = mcap::parse_data_end(records[i].body, records[i].size).data_section_crc;
  EXPECT_EQ(seen.data_section_crc, io::crc32(file.data(), seen.data_end_offset));
  return i;
}

// Each group of the summary section in one run, in the order written, and a SummaryOffset record
// for each run that says where it is.
void check_summary_offsets(const std::vector<Record>& records, std::size_t begin, std::size_t end,
                           std::size_t offsets_begin) {
  std::vector<std::pair<std::uint8_t, std::pair<std::uint64_t, std::uint64_t>>> runs;
  for (std::size_t i = begin; i < end; ++i) {
    const std::uint64_t length = mcap::kRecordHeaderSize + records[i].size;
    if (!runs.empty() && runs.back().first == records[i].opcode) {
      runs.back().second.second += length;
    } else {
      runs.push_back({records[i].opcode, {records[i].offset, length}});
    }
  }
  const std::vector<mcap::Opcode> order = {mcap::Opcode::Schema, mcap::Opcode::Channel,
                                           mcap::Opcode::ChunkIndex, mcap::Opcode::Statistics};
  std::size_t next = 0;
  for (const auto& run : runs) {
    while (next < order.size() && static_cast<std::uint8_t>(order[next]) != run.first) ++next;
    EXPECT_LT(next++, order.size())
        << "summary record 0x" << std::hex << int(run.first) << " out of its group";
  }
  ASSERT_EQ(records.size() - 1 - offsets_begin, runs.size());  // then the Footer
  for (std::size_t k = 0; k < runs.size(); ++k) {
    const Record& offset = records[offsets_begin + k];
    ASSERT_TRUE(is(offset, mcap::Opcode::SummaryOffset));
    Fields f = offset.fields();
    EXPECT_EQ(f.get<std::uint8_t>(), runs[k].first);
    EXPECT_EQ(f.get<std::uint64_t>(), runs[k].second.first);
    EXPECT_EQ(f.get<std::uint64_t>(), runs[k].second.second);
  }
}

void check_chunk_index(const Record& record, const SeenChunk& chunk) {
  const auto index = mcap::parse_chunk_index(record.body, record.size);
  EXPECT_EQ(index.message_start_time, chunk.header.message_start_time);
  EXPECT_EQ(index.message_end_time, chunk.header.message_end_time);
  EXPECT_EQ(index.chunk_start_offset, chunk.offset);
  EXPECT_EQ(index.chunk_length, chunk.length);
  EXPECT_EQ(index.message_index_length, chunk.message_index_length);
  EXPECT_EQ(index.compression, chunk.header.compression);
  EXPECT_EQ(index.compressed_size, chunk.header.records_size);
  EXPECT_EQ(index.uncompressed_size, chunk.header.uncompressed_size);
  Fields f = record.fields();
  for (int k = 0; k < 4; ++k) f.get<std::uint64_t>();
  const std::uint32_t map_bytes = f.get<std::uint32_t>();
  std::map<std::uint16_t, std::uint64_t> offsets;
  for (std::uint32_t k = 0; k < map_bytes / 10; ++k) {
    const auto channel = f.get<std::uint16_t>();
    offsets[channel] = f.get<std::uint64_t>();
  }
  EXPECT_EQ(offsets, chunk.message_index_offsets);
}

void check_statistics(const Record& record, const Recording& r, const SeenData& seen) {
  const auto stats = mcap::parse_statistics(record.body, record.size);
  EXPECT_EQ(stats.message_count, r.messages.size());
  EXPECT_EQ(stats.schema_count, r.schemas.size());
  EXPECT_EQ(stats.channel_count, r.channels.size());
  EXPECT_EQ(stats.attachment_count, 0u);
  EXPECT_EQ(stats.metadata_count, 0u);
  EXPECT_EQ(stats.chunk_count, seen.chunks.size());
  std::map<std::uint16_t, std::uint64_t> counts;
  for (std::size_t c = 0; c < r.channels.size(); ++c) counts[static_cast<std::uint16_t>(c + 1)] = 0;
  std::uint64_t start = ~std::uint64_t{0}, end = 0;
  for (const Written& m : r.messages) {
    ++counts[m.channel];
    start = std::min(start, m.log_time);
    end = std::max(end, m.log_time);
  }
  EXPECT_EQ(stats.message_start_time, r.messages.empty() ? 0 : start);
  EXPECT_EQ(stats.message_end_time, end);
  const std::map<std::uint16_t, std::uint64_t> stated(stats.channel_message_counts.begin(),
                                                      stats.channel_message_counts.end());
  EXPECT_EQ(stated, counts);
}

// The summary: the Schema and Channel records as added, a ChunkIndex per chunk that agrees with
// it, the statistics, the summary offsets, and the Footer's offsets and CRC.
void check_summary(const Bytes& file, const std::vector<Record>& records, std::size_t data_end,
                   const Recording& r, const SeenData& seen) {
  const Record& footer_record = records.back();
  ASSERT_TRUE(is(footer_record, mcap::Opcode::Footer));
  const auto footer = mcap::parse_footer(footer_record.body, footer_record.size);
  ASSERT_EQ(footer.summary_start, records.at(data_end + 1).offset);
  const std::size_t covered =
      footer_record.offset + mcap::kRecordHeaderSize + 16 - footer.summary_start;
  EXPECT_EQ(footer.summary_crc, io::crc32(file.data() + footer.summary_start, covered));
  std::size_t offsets_begin = data_end + 1;
  while (records[offsets_begin].offset < footer.summary_offset_start) ++offsets_begin;
  ASSERT_EQ(records[offsets_begin].offset, footer.summary_offset_start);
  check_summary_offsets(records, data_end + 1, offsets_begin, offsets_begin);
  std::size_t schemas = 0, channels = 0, chunks = 0, statistics = 0;
  for (std::size_t i = data_end + 1; i < offsets_begin; ++i) {
    const Record& record = records[i];
    if (is(record, mcap::Opcode::Schema)) {
      const auto schema = mcap::parse_schema(record.body, record.size);
      ASSERT_EQ(schema.id, ++schemas);
      EXPECT_EQ(schema.name, r.schemas[schemas - 1].name);
      EXPECT_EQ(schema.encoding, r.schemas[schemas - 1].encoding);
      EXPECT_EQ(schema_data(record), r.schemas[schemas - 1].data);
    } else if (is(record, mcap::Opcode::Channel)) {
      const auto channel = mcap::parse_channel(record.body, record.size);
      const ChannelDef& def = r.channels.at(channels++);
      EXPECT_EQ(channel.id, channels);
      EXPECT_EQ(channel.schema_id, def.schema);
      EXPECT_EQ(channel.topic, def.topic);
      EXPECT_EQ(channel.message_encoding, "cdr");
      auto metadata = def.metadata;
      metadata.emplace("offered_qos_profiles", "");
      EXPECT_EQ(channel_metadata(record), metadata);
    } else if (is(record, mcap::Opcode::ChunkIndex)) {
      ASSERT_LT(chunks, seen.chunks.size());
      check_chunk_index(record, seen.chunks[chunks++]);
    } else {
      ASSERT_TRUE(is(record, mcap::Opcode::Statistics));
      check_statistics(record, r, seen);
      ++statistics;
    }
  }
  EXPECT_EQ(schemas, r.schemas.size());
  EXPECT_EQ(channels, r.channels.size());
  EXPECT_EQ(chunks, seen.chunks.size());
  EXPECT_EQ(statistics, 1u);
}

// ---- The tests.

TEST(McapWriter, EveryMessageReadsBackThroughTheSummaryAndByScan) {
  TempDir dir;
  const Recording r = make_recording(600);
  const auto want = expected_stream(r, r.messages.size());
  for (const char* compression : kCompressions) {
    SCOPED_TRACE(compression);
    const fs::path path = dir / (std::string("out_") + compression + ".mcap");
    write_file(path, small_chunks(compression), r);
    for (const bool use_summary : {true, false}) {
      SCOPED_TRACE(use_summary ? "summary" : "scan");
      McapOptions options;
      options.use_summary = use_summary;
      auto reader = open_mcap(path, options);
      ASSERT_EQ(reader->topics().size(), r.channels.size());
      for (std::size_t c = 0; c < r.channels.size(); ++c) {
        const TopicInfo& topic = reader->topics()[c];
        EXPECT_EQ(topic.name, r.channels[c].topic);
        EXPECT_EQ(topic.type, r.schemas[r.channels[c].schema - 1].name);
        EXPECT_EQ(topic.serialization, Serialization::Cdr);
        const auto count = std::count_if(r.messages.begin(), r.messages.end(),
                                         [&](const Written& m) { return m.channel == c + 1; });
        EXPECT_EQ(topic.message_count, static_cast<std::uint64_t>(count));
      }
      EXPECT_EQ(reader->start_time_ns(), want.front().time);
      EXPECT_EQ(reader->end_time_ns(), want.back().time);
      expect_same_stream(read_stream(*reader), want);
    }
  }
}

TEST(McapWriter, RecordsAgreeWithTheSpecAndTheSummaryWithTheChunks) {
  TempDir dir;
  const Recording r = make_recording(600);
  for (const char* compression : kCompressions) {
    SCOPED_TRACE(compression);
    const fs::path path = dir / "out.mcap";
    McapWriterOptions options = small_chunks(compression);
    options.overwrite = true;
    write_file(path, options, r);
    const Bytes file = read_file(path);
    const std::vector<Record> records = records_of(file);
    SeenData seen;
    const std::size_t data_end = check_data_section(file, records, seen);
    ASSERT_LT(data_end, records.size());
    EXPECT_GT(seen.chunks.size(), 20u);  // 600 messages of ~300 bytes in 4 kB chunks
    for (const SeenChunk& chunk : seen.chunks) EXPECT_EQ(chunk.header.compression, compression);
    // The messages as written, in the order written, each with its index on its channel.
    ASSERT_EQ(seen.messages.size(), r.messages.size());
    std::map<std::uint16_t, std::uint32_t> sequence;
    for (std::size_t i = 0; i < r.messages.size(); ++i) {
      const Written &got = seen.messages[i], &want = r.messages[i];
      ASSERT_EQ(got.channel, want.channel) << i;
      ASSERT_EQ(got.log_time, want.log_time) << i;
      ASSERT_EQ(got.publish_time, want.publish_time) << i;
      ASSERT_EQ(got.data, want.data) << i;
      ASSERT_EQ(seen.sequences[i], sequence[want.channel]++) << i;
    }
    check_summary(file, records, data_end, r, seen);
  }
}

// Schema texts by schema name, from a file's Schema records.
std::map<std::string, std::pair<std::string, std::string>> schemas_of(const Bytes& file) {
  std::map<std::string, std::pair<std::string, std::string>> schemas;
  for (const Record& record : records_of(file)) {
    if (!is(record, mcap::Opcode::Schema)) continue;
    const auto schema = mcap::parse_schema(record.body, record.size);
    schemas[schema.name] = {schema.encoding, schema_data(record)};
  }
  return schemas;
}

TEST(McapWriter, CopyOfTheS3eLayoutBagReadsLikeTheOriginal) {
  TempDir dir;
  const fs::path original =
      fs::path(COLRIO_SHARED_DATA) / "rosbag2/s3e_layout/s3e_layout_zstd.mcap";
  const auto schemas = schemas_of(read_file(original));
  ASSERT_EQ(schemas.size(), 3u);
  auto source = open_mcap(original);
  const auto want = read_stream(*source);
  ASSERT_EQ(want.size(), 480u);
  for (const char* compression : {"zstd", "lz4"}) {
    SCOPED_TRACE(compression);
    const fs::path copy = dir / (std::string("copy_") + compression + ".mcap");
    McapWriterOptions options;
    options.compression = compression;
    {
      McapWriter writer(copy, options);
      std::vector<std::uint16_t> channel_of;
      for (const TopicInfo& topic : source->topics()) {
        const auto& [encoding, data] = schemas.at(topic.type);
        channel_of.push_back(
            writer.add_channel(writer.add_schema(topic.type, encoding, data), topic.name));
      }
      auto again = open_mcap(original);
      for (BagMessage m; again->next(m);) {
        const auto t = static_cast<std::uint64_t>(m.receive_time_ns);
        writer.write(channel_of[m.topic], t, t, m.data.data(), m.data.size());
      }
    }  // closed by the destructor
    EXPECT_EQ(schemas_of(read_file(copy)), schemas);
    for (const bool use_summary : {true, false}) {
      McapOptions read_options;
      read_options.use_summary = use_summary;
      auto reader = open_mcap(copy, read_options);
      ASSERT_EQ(reader->topics().size(), source->topics().size());
      for (std::size_t i = 0; i < reader->topics().size(); ++i) {
        EXPECT_EQ(reader->topics()[i].name, source->topics()[i].name);
        EXPECT_EQ(reader->topics()[i].type, source->topics()[i].type);
        EXPECT_EQ(reader->topics()[i].message_count, source->topics()[i].message_count);
      }
      expect_same_stream(read_stream(*reader), want);
    }
  }
}

// While recording, the file is a complete MCAP file (without summary) after every chunk: it holds
// exactly the messages written up to the last chunk, which is what a killed process leaves.
TEST(McapWriter, TheFileIsCompleteAfterEveryChunk) {
  TempDir dir;
  const fs::path path = dir / "live.mcap";
  const Recording r = make_recording(300);
  McapWriter writer(path, small_chunks("zstd"));
  declare(writer, r);
  const Bytes empty = read_file(path);
  EXPECT_TRUE(open_mcap_bytes(empty, "empty")->topics().empty());
  std::uintmax_t size = fs::file_size(path);
  std::size_t snapshots = 0;
  for (std::size_t i = 0; i < r.messages.size(); ++i) {
    write_message(writer, r.messages[i]);
    if (fs::file_size(path) == size) continue;
    size = fs::file_size(path);
    ++snapshots;
    const Bytes now = read_file(path);
    for (const bool use_summary : {true, false}) {
      McapOptions options;
      options.use_summary = use_summary;
      auto reader = open_mcap_bytes(now, "snapshot", options);
      expect_same_stream(read_stream(*reader), expected_stream(r, i + 1));
    }
  }
  EXPECT_GT(snapshots, 10u);
  writer.close();
  expect_same_stream(read_stream(*open_mcap(path)), expected_stream(r, r.messages.size()));
}

// Runs `child` in a forked process and returns its wait status.
template <class F>
int in_child_process(F&& child) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    try {
      child();
    } catch (...) {
      ::_exit(100);
    }
    ::_exit(101);
  }
  int status = 0;
  EXPECT_EQ(::waitpid(pid, &status, 0), pid);
  return status;
}

// A recording process killed by SIGKILL (no destructor, no close): the file reads, with every
// message of its complete chunks; what is lost is the open chunk, under chunk_size bytes.
TEST(McapWriter, AKilledRecordingKeepsItsCompleteChunks) {
  TempDir dir;
  const fs::path path = dir / "killed.mcap";
  const Recording r = make_recording(600);
  const std::size_t written = 450;
  const McapWriterOptions options = small_chunks("lz4");
  const int status = in_child_process([&] {
    McapWriter writer(path, options);
    declare(writer, r);
    for (std::size_t i = 0; i < written; ++i) write_message(writer, r.messages[i]);
    ::kill(::getpid(), SIGKILL);
  });
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << status;
  for (const bool use_summary : {true, false}) {
    McapOptions read_options;
    read_options.use_summary = use_summary;
    const auto got = read_stream(*open_mcap(path, read_options));
    ASSERT_GT(got.size(), 0u);
    ASSERT_LE(got.size(), written);
    expect_same_stream(got, expected_stream(r, got.size()));
    std::uint64_t lost_bytes = 0;  // the Message records of the open chunk
    for (std::size_t i = got.size(); i < written; ++i) {
      lost_bytes += mcap::kRecordHeaderSize + mcap::kMessageFixedSize + r.messages[i].data.size();
    }
    EXPECT_LT(lost_bytes, options.chunk_size);
  }
}

// A write refused by the system (here the file size limit, as a full disk would) throws a BagError
// naming the file and the system's reason; every later call throws; the file keeps every complete
// chunk.
TEST(McapWriter, AFailedWriteIsReportedAndTheFileKeepsItsCompleteChunks) {
  TempDir dir;
  const fs::path path = dir / "limited.mcap";
  const Recording r = make_recording(600);
  constexpr rlim_t kLimit = 48 * 1024;
  const int status = in_child_process([&] {
    const rlimit limit{kLimit, kLimit};
    if (::setrlimit(RLIMIT_FSIZE, &limit) != 0 || ::signal(SIGXFSZ, SIG_IGN) == SIG_ERR) _exit(10);
    McapWriter writer(path, small_chunks(""));
    declare(writer, r);
    try {
      for (const Written& m : r.messages) write_message(writer, m);
      writer.close();
    } catch (const BagError& e) {
      const std::string what = e.what();
      if (what.find(path.string()) == std::string::npos) _exit(11);
      if (what.find(std::strerror(EFBIG)) == std::string::npos) _exit(12);
      try {
        write_message(writer, r.messages[0]);
        _exit(13);
      } catch (const BagError& again) {
        if (std::string(again.what()).find("failed earlier") == std::string::npos) _exit(14);
      }
      try {
        writer.close();
        _exit(15);
      } catch (const BagError&) {
        _exit(0);
      }
    }
    _exit(16);  // nothing failed
  });
  ASSERT_TRUE(WIFEXITED(status)) << status;
  ASSERT_EQ(WEXITSTATUS(status), 0);
  EXPECT_LE(fs::file_size(path), kLimit);
  for (const bool use_summary : {true, false}) {
    McapOptions options;
    options.use_summary = use_summary;
    const auto got = read_stream(*open_mcap(path, options));
    ASSERT_GT(got.size(), 0u);
    expect_same_stream(got, expected_stream(r, got.size()));
  }
}

TEST(McapWriter, RefusesBadCalls) {
  TempDir dir;
  const fs::path path = dir / "bad.mcap";
  McapWriterOptions gzip;
  gzip.compression = "gzip";
  EXPECT_THROW(McapWriter(path, gzip), std::invalid_argument);
  EXPECT_FALSE(fs::exists(path));

  McapWriter writer(path);
  const std::string file = path.string();
  expect_bag_error([&] { writer.add_schema("", "ros2msg", "x"); }, file, "needs a name");
  expect_bag_error([&] { writer.add_schema("a/msg/B", "", "int32 x\n"); }, file, "no encoding");
  const std::uint16_t schema = writer.add_schema("std_msgs/msg/String", "ros2msg", "string data\n");
  EXPECT_EQ(writer.add_schema("std_msgs/msg/String", "ros2msg", "string data\n"), schema);
  EXPECT_NE(writer.add_schema("std_msgs/msg/String", "ros2msg", "string data # other\n"), schema);
  expect_bag_error([&] { writer.add_channel(7, "/x"); }, file, "schema 7");
  expect_bag_error([&] { writer.add_channel(schema, ""); }, file, "needs a topic");
  expect_bag_error([&] { writer.add_channel(schema, "/x", ""); }, file, "no message encoding");
  const std::uint16_t channel = writer.add_channel(schema, "/chatter");
  const std::uint8_t body[4] = {0, 1, 0, 0};
  expect_bag_error([&] { writer.write(0, 1, 1, body, 4); }, file, "channel 0");
  expect_bag_error([&] { writer.write(channel + 1, 1, 1, body, 4); }, file, "was not added");
  expect_bag_error([&] { writer.write(channel, 1, 1, nullptr, 4); }, file, "no data");
  writer.write(channel, 5, 5, body, 4);
  writer.close();
  writer.close();  // idempotent
  expect_bag_error([&] { writer.write(channel, 6, 6, body, 4); }, file, "write after close()");
  expect_bag_error([&] { writer.add_schema("a/msg/B", "ros2msg", ""); }, file, "after close()");
  expect_bag_error([&] { writer.add_channel(schema, "/y"); }, file, "add_channel after close()");
  const auto got = read_stream(*open_mcap(path));
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].topic, "/chatter");
  EXPECT_EQ(got[0].data, Bytes(body, body + 4));
}

TEST(McapWriter, RefusesAnExistingFileUnlessToldToOverwrite) {
  TempDir dir;
  const fs::path path = dir / "exists.mcap";
  const Recording r = make_recording(20);
  write_file(path, {}, r);
  const Bytes before = read_file(path);
  expect_bag_error([&] { McapWriter again(path); }, path.string(), "the file exists");
  EXPECT_EQ(read_file(path), before);
  McapWriterOptions overwrite;
  overwrite.overwrite = true;
  Recording fewer = r;
  fewer.messages.resize(5);
  write_file(path, overwrite, fewer);
  expect_same_stream(read_stream(*open_mcap(path)), expected_stream(fewer, 5));
}

TEST(McapWriter, UnwritablePathsAndAFullDiskAreErrorsNamingTheFile) {
  TempDir dir;
  const fs::path regular = dir / "regular_file";
  std::ofstream(regular) << "x";
  const fs::path under_a_file = regular / "out.mcap";
  expect_bag_error([&] { McapWriter w(under_a_file); }, under_a_file.string(),
                   std::strerror(ENOTDIR));
  const fs::path no_dir = dir / "missing" / "out.mcap";
  expect_bag_error([&] { McapWriter w(no_dir); }, no_dir.string(), std::strerror(ENOENT));
  // /dev/full takes the open and refuses every write with ENOSPC, as a full disk does.
  if (!fs::is_character_file("/dev/full")) GTEST_SKIP() << "no /dev/full";
  McapWriterOptions overwrite;
  overwrite.overwrite = true;  // /dev/full exists; O_TRUNC leaves a device alone
  expect_bag_error([&] { McapWriter w("/dev/full", overwrite); }, "/dev/full",
                   std::strerror(ENOSPC));
}

// No messages: a valid file whose summary lists the channels, each with 0 messages (a scan finds
// no channel: they are written with their first message).
TEST(McapWriter, ARecordingWithoutMessagesIsAValidFile) {
  TempDir dir;
  Recording r = make_recording(0);
  const fs::path path = dir / "empty.mcap";
  write_file(path, {}, r);
  auto reader = open_mcap(path);
  ASSERT_EQ(reader->topics().size(), r.channels.size());
  for (const TopicInfo& topic : reader->topics()) EXPECT_EQ(topic.message_count, 0u);
  EXPECT_TRUE(read_stream(*reader).empty());
  const Bytes file = read_file(path);
  const auto records = records_of(file);
  SeenData seen;
  const std::size_t data_end = check_data_section(file, records, seen);
  EXPECT_TRUE(seen.chunks.empty());
  check_summary(file, records, data_end, r, seen);
  McapOptions scan;
  scan.use_summary = false;
  EXPECT_TRUE(open_mcap(path, scan)->topics().empty());
}

}  // namespace
}  // namespace colrio::bag
