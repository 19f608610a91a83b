// The MCAP reader against the s3e_layout reference bag (expected.json, written by @mcap/core and
// checked by three other readers), and against files built here record by record: lz4 chunks,
// chunks overlapping in time, messages out of order, loose messages, and broken files.
#include <gtest/gtest.h>
#include <lz4frame.h>
#include <unistd.h>
#include <zstd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/mcap.hpp"
#include "colrio/io/dataset.hpp"

namespace colrio::bag {
namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<std::uint8_t>;

const fs::path kRefDir = fs::path(COLRIO_SHARED_DATA) / "rosbag2/s3e_layout";
const char* const kRefFiles[] = {"s3e_layout.mcap", "s3e_layout_zstd.mcap"};

Bytes read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_file(const fs::path& path, const Bytes& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
}

nlohmann::json expected() {
  std::ifstream in(kRefDir / "expected.json");
  return nlohmann::json::parse(in);
}

struct Read {
  std::size_t topic = 0;
  std::int64_t time = 0;
  std::uint64_t index = 0;
  Bytes data;
  bool operator==(const Read& o) const {
    return topic == o.topic && time == o.time && index == o.index && data == o.data;
  }
};

std::vector<Read> read_all(BagReader& reader) {
  std::vector<Read> all;
  BagMessage message;
  while (reader.next(message)) {
    all.push_back(Read{message.topic, message.receive_time_ns, message.index, message.data});
  }
  return all;
}

std::string hex(const std::uint8_t* p, std::size_t n) {
  static const char* const digits = "0123456789abcdef";
  std::string text;
  for (std::size_t i = 0; i < n; ++i) (text += digits[p[i] >> 4]) += digits[p[i] & 0xF];
  return text;
}

// A scratch directory of this test process, removed at the end.
class TempDir {
 public:
  TempDir()
      : path_(fs::temp_directory_path() / ("colrio_mcap_test_" + std::to_string(::getpid()))) {
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

// ---- A minimal MCAP writer, field by field as the spec lays the records out.

template <class T>
void put(Bytes& out, T value) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(&value);
  out.insert(out.end(), p, p + sizeof(T));
}
void put_string(Bytes& out, const std::string& text) {
  put<std::uint32_t>(out, static_cast<std::uint32_t>(text.size()));
  out.insert(out.end(), text.begin(), text.end());
}
void append(Bytes& out, const Bytes& more) { out.insert(out.end(), more.begin(), more.end()); }

Bytes record(std::uint8_t opcode, const Bytes& body) {
  Bytes out{opcode};
  put<std::uint64_t>(out, body.size());
  append(out, body);
  return out;
}

const Bytes kMagic = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};

Bytes schema_record(std::uint16_t id, const std::string& name) {
  Bytes body;
  put(body, id);
  put_string(body, name);
  put_string(body, "ros2msg");
  put_string(body, "float64 x\n");  // data: uint32 length + bytes, like a string
  return record(0x03, body);
}

Bytes channel_record(std::uint16_t id, std::uint16_t schema, const std::string& topic,
                     const std::string& encoding) {
  Bytes body;
  put(body, id);
  put(body, schema);
  put_string(body, topic);
  put_string(body, encoding);
  Bytes map;
  put_string(map, "offered_qos_profiles");
  put_string(map, "");
  put<std::uint32_t>(body, static_cast<std::uint32_t>(map.size()));
  append(body, map);
  return record(0x04, body);
}

struct TestMessage {
  std::uint16_t channel = 0;
  std::uint64_t time = 0;
  Bytes data;
};

Bytes message_record(const TestMessage& m) {
  Bytes body;
  put(body, m.channel);
  put<std::uint32_t>(body, 0);
  put(body, m.time);
  put(body, m.time);
  append(body, m.data);
  return record(0x05, body);
}

Bytes compress(const std::string& compression, const Bytes& raw) {
  if (compression == "lz4") {
    Bytes out(LZ4F_compressFrameBound(raw.size(), nullptr));
    const std::size_t n =
        LZ4F_compressFrame(out.data(), out.size(), raw.data(), raw.size(), nullptr);
    EXPECT_FALSE(LZ4F_isError(n));
    out.resize(n);
    return out;
  }
  if (compression == "zstd") {
    Bytes out(ZSTD_compressBound(raw.size()));
    out.resize(ZSTD_compress(out.data(), out.size(), raw.data(), raw.size(), 3));
    return out;
  }
  return raw;  // "" and the unknown compressions of the error tests
}

class McapBuilder {
 public:
  McapBuilder() {
    append(file_, kMagic);
    Bytes header;
    put_string(header, "ros2");
    put_string(header, "colrio mcap_test");
    append(file_, record(0x01, header));
  }

  void add(const Bytes& records) { append(file_, records); }
  void loose(const TestMessage& m) { append(file_, message_record(m)); }

  // A chunk of `prefix` (schemas, channels) and the messages, in this order.
  void chunk(const Bytes& prefix, const std::vector<TestMessage>& messages,
             const std::string& compression, std::uint64_t stated_size = ~std::uint64_t{0}) {
    Bytes raw = prefix;
    std::uint64_t start = ~std::uint64_t{0}, end = 0;
    std::vector<std::uint16_t> channels;
    for (const auto& m : messages) {
      append(raw, message_record(m));
      start = std::min(start, m.time);
      end = std::max(end, m.time);
      first_time_ = std::min(first_time_, m.time);
      last_time_ = std::max(last_time_, m.time);
      if (std::find(channels.begin(), channels.end(), m.channel) == channels.end())
        channels.push_back(m.channel);
      ++counts_[m.channel];
    }
    if (messages.empty()) start = 0;
    const Bytes stored = compress(compression, raw);
    Bytes body;
    put(body, start);
    put(body, end);
    put<std::uint64_t>(body, stated_size == ~std::uint64_t{0} ? raw.size() : stated_size);
    put<std::uint32_t>(body, io::crc32(raw.data(), raw.size()));
    put_string(body, compression);
    put<std::uint64_t>(body, stored.size());
    append(body, stored);
    Bytes index;  // the ChunkIndex for the summary
    put(index, start + index_start_error);
    put(index, end);
    put<std::uint64_t>(index, file_.size());
    put<std::uint64_t>(index, 9 + body.size());
    put<std::uint32_t>(index, static_cast<std::uint32_t>(channels.size() * 10));
    for (auto c : channels) {
      put(index, c);
      put<std::uint64_t>(index, 0);
    }
    put<std::uint64_t>(index, 0);
    put_string(index, compression);
    put<std::uint64_t>(index, stored.size());
    put<std::uint64_t>(index, raw.size());
    chunk_indexes_.push_back(record(0x08, index));
    append(file_, record(0x06, body));
  }

  // DataEnd, then (if `summary_records`) a summary of them, the chunk indexes and statistics.
  Bytes finish(const Bytes* summary_records = nullptr) {
    Bytes end;
    put<std::uint32_t>(end, io::crc32(file_.data(), file_.size()));
    append(file_, record(0x0F, end));
    std::uint64_t summary_start = 0;
    if (summary_records) {
      summary_start = file_.size();
      append(file_, *summary_records);
      for (const auto& index : chunk_indexes_) append(file_, index);
      append(file_, statistics());
    }
    Bytes footer{0x02};
    put<std::uint64_t>(footer, 20);
    put(footer, summary_start);
    put<std::uint64_t>(footer, 0);
    const std::size_t covered_from = summary_start ? summary_start : file_.size();
    Bytes crc_input(file_.begin() + static_cast<long>(covered_from), file_.end());
    append(crc_input, footer);
    put<std::uint32_t>(footer, summary_start ? io::crc32(crc_input.data(), crc_input.size()) : 0);
    append(file_, footer);
    append(file_, kMagic);
    return file_;
  }

 private:
  Bytes statistics() const {
    Bytes body;
    std::uint64_t total = 0;
    for (const auto& [c, n] : counts_) total += n;
    put(body, total);
    put<std::uint16_t>(body, 0);
    put<std::uint32_t>(body, static_cast<std::uint32_t>(counts_.size()));
    put<std::uint32_t>(body, 0);
    put<std::uint32_t>(body, 0);
    put<std::uint32_t>(body, static_cast<std::uint32_t>(chunk_indexes_.size()));
    put<std::uint64_t>(body, total ? first_time_ : 0);
    put<std::uint64_t>(body, total ? last_time_ : 0);
    put<std::uint32_t>(body, static_cast<std::uint32_t>(counts_.size() * 10));
    for (const auto& [c, n] : counts_) {
      put(body, c);
      put(body, n);
    }
    return record(0x0B, body);
  }

  Bytes file_;
  std::vector<Bytes> chunk_indexes_;

 public:
  std::uint64_t index_start_error = 0;  // added to the chunk indexes' start times: a lying summary

 private:
  std::map<std::uint16_t, std::uint64_t> counts_;
  std::uint64_t first_time_ = ~std::uint64_t{0}, last_time_ = 0;
};

Bytes payload(std::uint64_t time, std::size_t n) {
  Bytes data(n);
  for (std::size_t i = 0; i < n; ++i) data[i] = static_cast<std::uint8_t>(time * 31 + i);
  return data;
}

// Two topics: /a (cdr, channel 1) and /b (ros1, channel 2).
Bytes declarations() {
  Bytes records = schema_record(1, "pkg/msg/A");
  append(records, schema_record(2, "pkg/B"));
  append(records, channel_record(1, 1, "/a", "cdr"));
  append(records, channel_record(2, 2, "/b", "ros1"));
  return records;
}

// What the file must read back as: all messages in file order, stably sorted by time.
std::vector<Read> reference_stream(std::vector<TestMessage> in_file_order) {
  std::stable_sort(in_file_order.begin(), in_file_order.end(),
                   [](const TestMessage& a, const TestMessage& b) { return a.time < b.time; });
  std::vector<Read> out;
  std::map<std::size_t, std::uint64_t> next_index;
  for (const auto& m : in_file_order) {
    const std::size_t topic = m.channel - 1u;
    out.push_back(Read{topic, static_cast<std::int64_t>(m.time), next_index[topic]++, m.data});
  }
  return out;
}

// Expects `run` to throw a BagError whose text names the file and contains `needle`.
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

void read_through(const Bytes& bytes, const std::string& name, const McapOptions& options = {}) {
  auto reader = open_mcap_bytes(bytes, name, options);
  read_all(*reader);
}

// ---- The reference bag.

TEST(McapReference, TopicsTypesCountsAndTimes) {
  const auto json = expected();
  for (const char* file : kRefFiles) {
    SCOPED_TRACE(file);
    auto reader = open_mcap(kRefDir / file);
    const auto& topics = reader->topics();
    ASSERT_EQ(topics.size(), json["topics"].size());
    for (const auto& t : json["topics"]) {
      const auto index = static_cast<std::size_t>(t["mcap_channel_id"].get<int>() - 1);  // ids 1..9
      ASSERT_LT(index, topics.size());
      EXPECT_EQ(topics[index].name, t["name"].get<std::string>());
      EXPECT_EQ(topics[index].type, t["type"].get<std::string>());
      EXPECT_EQ(topics[index].serialization, Serialization::Cdr);
      EXPECT_EQ(topics[index].message_count, t["message_count"].get<std::uint64_t>());
    }
    EXPECT_EQ(reader->start_time_ns(), json["first_timestamp_ns"].get<std::int64_t>());
    EXPECT_EQ(reader->end_time_ns(), json["last_timestamp_ns"].get<std::int64_t>());
    EXPECT_EQ(reader->path(), kRefDir / file);
  }
}

void expect_reference_stream(const std::vector<Read>& all, const BagReader& reader) {
  const auto json = expected();
  ASSERT_EQ(all.size(), json["message_count"].get<std::size_t>());
  for (std::size_t i = 1; i < all.size(); ++i) {
    ASSERT_LE(all[i - 1].time, all[i].time) << "message " << i;
    // Equal times are stored in topic (= channel id) order.
    if (all[i - 1].time == all[i].time) {
      ASSERT_LT(all[i - 1].topic, all[i].topic) << i;
    }
  }
  for (const auto& t : json["topics"]) {
    const std::string name = t["name"];
    SCOPED_TRACE(name);
    const long topic = reader.find_topic(name);
    ASSERT_GE(topic, 0);
    std::vector<const Read*> mine;
    for (const auto& r : all) {
      if (r.topic == static_cast<std::size_t>(topic)) mine.push_back(&r);
    }
    ASSERT_EQ(mine.size(), t["message_count"].get<std::size_t>());
    std::uint64_t total = 0;
    for (std::size_t i = 0; i < mine.size(); ++i) {
      EXPECT_EQ(mine[i]->index, i);
      total += mine[i]->data.size();
    }
    EXPECT_EQ(total, t["total_blob_bytes"].get<std::uint64_t>());
    EXPECT_EQ(mine.front()->time, t["first_timestamp_ns"].get<std::int64_t>());
    EXPECT_EQ(mine.back()->time, t["last_timestamp_ns"].get<std::int64_t>());
    const Bytes& first = mine.front()->data;
    EXPECT_EQ(first.size(), t["first_blob_bytes"].get<std::size_t>());
    ASSERT_GE(first.size(), 16u);
    EXPECT_EQ(hex(first.data(), 16), t["first_blob_head_hex"].get<std::string>());
  }
}

TEST(McapReference, StreamMatchesExpected) {
  for (const char* file : kRefFiles) {
    SCOPED_TRACE(file);
    auto reader = open_mcap(kRefDir / file);
    expect_reference_stream(read_all(*reader), *reader);
  }
}

TEST(McapReference, PlainAndZstdFilesHoldTheSameBytes) {
  auto plain = open_mcap(kRefDir / kRefFiles[0]);
  auto zstd = open_mcap(kRefDir / kRefFiles[1]);
  EXPECT_TRUE(read_all(*plain) == read_all(*zstd));
}

TEST(McapReference, SelectOneTopic) {
  const auto json = expected();
  const auto& bob_imu = json["topics"][4];
  ASSERT_EQ(bob_imu["name"], "/Bob/imu/data");
  for (const char* file : kRefFiles) {
    SCOPED_TRACE(file);
    auto reader = open_mcap(kRefDir / file);
    reader->select({"/Bob/imu/data"});
    const auto all = read_all(*reader);
    ASSERT_EQ(all.size(), bob_imu["message_count"].get<std::size_t>());
    for (std::size_t i = 0; i < all.size(); ++i) {
      EXPECT_EQ(all[i].topic, static_cast<std::size_t>(reader->find_topic("/Bob/imu/data")));
      EXPECT_EQ(all[i].index, i);
    }
    EXPECT_EQ(all.front().time, bob_imu["first_timestamp_ns"].get<std::int64_t>());
    EXPECT_EQ(all.back().time, bob_imu["last_timestamp_ns"].get<std::int64_t>());
    EXPECT_EQ(hex(all.front().data.data(), 16), bob_imu["first_blob_head_hex"].get<std::string>());
    auto again = open_mcap(kRefDir / file);
    EXPECT_THROW(again->select({"/Dave/imu/data"}), BagError);
  }
}

TEST(McapReference, LinearScanGivesTheSameStream) {
  for (const char* file : kRefFiles) {
    SCOPED_TRACE(file);
    auto indexed = open_mcap(kRefDir / file);
    McapOptions scan;
    scan.use_summary = false;
    auto linear = open_mcap(kRefDir / file, scan);
    ASSERT_EQ(linear->topics().size(), indexed->topics().size());
    for (std::size_t i = 0; i < linear->topics().size(); ++i) {
      EXPECT_EQ(linear->topics()[i].name, indexed->topics()[i].name);
      EXPECT_EQ(linear->topics()[i].type, indexed->topics()[i].type);
      EXPECT_EQ(linear->topics()[i].message_count, indexed->topics()[i].message_count);  // counted
    }
    EXPECT_EQ(linear->start_time_ns(), indexed->start_time_ns());
    EXPECT_EQ(linear->end_time_ns(), indexed->end_time_ns());
    const auto all = read_all(*linear);
    expect_reference_stream(all, *linear);
    EXPECT_TRUE(all == read_all(*indexed));
  }
}

// `head` closed with a Footer saying "no summary" and the final magic.
Bytes closed(Bytes head) {
  Bytes footer{0x02};
  put<std::uint64_t>(footer, 20);
  put<std::uint64_t>(footer, 0);
  put<std::uint64_t>(footer, 0);
  put<std::uint32_t>(footer, 0);
  append(head, footer);
  append(head, kMagic);
  return head;
}

std::uint64_t summary_start_of(const Bytes& file) {
  std::uint64_t start;
  std::memcpy(&start, file.data() + file.size() - 8 - 20, 8);
  return start;
}

// The file cut at summary_start and closed again: the reader must scan.
Bytes without_summary(const Bytes& file) {
  return closed(Bytes(file.begin(), file.begin() + static_cast<long>(summary_start_of(file))));
}

TEST(McapReference, FileWithoutSummaryGivesTheSameStream) {
  TempDir dir;
  for (const char* file : kRefFiles) {
    SCOPED_TRACE(file);
    const Bytes original = read_file(kRefDir / file);
    const fs::path copy = dir.path() / file;
    write_file(copy, without_summary(original));
    ASSERT_LT(fs::file_size(copy), original.size());
    auto reader = open_bag(copy);  // by extension
    expect_reference_stream(read_all(*reader), *reader);
    const auto json = expected();
    for (const auto& t : json["topics"]) {
      EXPECT_EQ(reader->topics()[reader->find_topic(t["name"])].message_count,
                t["message_count"].get<std::uint64_t>());
    }
  }
}

TEST(McapReference, DamagedSummaryFallsBackToTheScan) {
  for (const char* file : kRefFiles) {
    SCOPED_TRACE(file);
    Bytes bytes = read_file(kRefDir / file);
    bytes[summary_start_of(bytes) + 40] ^=
        0x5A;  // inside the first repeated Schema: the summary CRC fails
    auto reader = open_mcap_bytes(bytes, file);
    expect_reference_stream(read_all(*reader), *reader);
    // A Footer pointing past itself is as good as no summary.
    Bytes bad_footer = read_file(kRefDir / file);
    const std::uint64_t past = bad_footer.size();
    std::memcpy(bad_footer.data() + bad_footer.size() - 8 - 20, &past, 8);
    auto reader2 = open_mcap_bytes(bad_footer, file);
    expect_reference_stream(read_all(*reader2), *reader2);
  }
}

// ---- Files built here.

// lz4 and stored chunks whose time ranges overlap, messages out of order inside a chunk, ties
// across chunks; with a summary and without one.
std::vector<TestMessage> overlapping_messages(std::vector<std::vector<TestMessage>>& chunks) {
  chunks = {
      {{1, 10, payload(10, 40)},
       {2, 30, payload(30, 7)},
       {1, 20, payload(20, 40)},
       {2, 40, payload(40, 7)}},
      {{1, 25, payload(25, 40)}, {2, 30, payload(31, 9)}, {1, 50, payload(50, 3000)}},
      {{2, 60, payload(60, 1)}, {1, 60, payload(61, 2)}, {2, 70, payload(70, 0)}},
  };
  std::vector<TestMessage> all;
  for (const auto& c : chunks) all.insert(all.end(), c.begin(), c.end());
  return all;
}

TEST(McapBuilt, Lz4ChunksOverlappingInTimeReadBackInOrder) {
  std::vector<std::vector<TestMessage>> chunks;
  const auto all = overlapping_messages(chunks);
  const auto reference = reference_stream(all);
  for (const bool summary : {true, false}) {
    SCOPED_TRACE(summary ? "with summary" : "without summary");
    McapBuilder builder;
    builder.chunk(declarations(), chunks[0], "lz4");
    builder.chunk({}, chunks[1], "lz4");
    builder.chunk({}, chunks[2], "");
    const Bytes decl = declarations();
    const Bytes file = builder.finish(summary ? &decl : nullptr);
    for (const bool use_summary : {true, false}) {
      McapOptions options;
      options.use_summary = use_summary;
      auto reader = open_mcap_bytes(file, "built.mcap", options);
      ASSERT_EQ(reader->topics().size(), 2u);
      EXPECT_EQ(reader->topics()[0].name, "/a");
      EXPECT_EQ(reader->topics()[0].type, "pkg/msg/A");
      EXPECT_EQ(reader->topics()[0].serialization, Serialization::Cdr);
      EXPECT_EQ(reader->topics()[1].type, "pkg/B");
      EXPECT_EQ(reader->topics()[1].serialization, Serialization::Ros1);
      // From the statistics, or counted by the scan.
      EXPECT_EQ(reader->topics()[0].message_count, 5u);
      EXPECT_EQ(reader->topics()[1].message_count, 5u);
      EXPECT_EQ(reader->start_time_ns(), 10);
      EXPECT_EQ(reader->end_time_ns(), 70);
      EXPECT_TRUE(read_all(*reader) == reference);
    }
    auto only_b = open_mcap_bytes(file, "built.mcap");
    only_b->select({"/b"});
    std::vector<Read> b_reference;
    for (const auto& r : reference) {
      if (r.topic == 1) b_reference.push_back(r);
    }
    EXPECT_TRUE(read_all(*only_b) == b_reference);
  }
}

TEST(McapBuilt, LooseMessagesOutOfOrderWithoutSummary) {
  McapBuilder builder;
  builder.add(declarations());
  const std::vector<TestMessage> loose = {
      {1, 100, payload(100, 12)}, {2, 90, payload(90, 5)}, {1, 100, payload(101, 6)}};
  for (const auto& m : loose) builder.loose(m);
  const std::vector<TestMessage> chunked = {{2, 95, payload(95, 4)}, {1, 120, payload(120, 8)}};
  builder.chunk({}, chunked, "lz4");
  std::vector<TestMessage> all = loose;
  all.insert(all.end(), chunked.begin(), chunked.end());
  auto reader = open_mcap_bytes(builder.finish(), "loose.mcap");
  EXPECT_EQ(reader->topics()[0].message_count, 3u);
  EXPECT_EQ(reader->topics()[1].message_count, 2u);
  EXPECT_TRUE(read_all(*reader) == reference_stream(all));
}

TEST(McapBuilt, EmptyFile) {
  McapBuilder builder;
  builder.add(declarations());
  auto reader = open_mcap_bytes(builder.finish(), "empty.mcap");
  EXPECT_EQ(reader->topics().size(), 2u);
  EXPECT_EQ(reader->start_time_ns(), 0);
  EXPECT_EQ(reader->end_time_ns(), 0);
  BagMessage message;
  EXPECT_FALSE(reader->next(message));
}

// ---- Broken files: always a BagError naming the file, never a crash or a hang.

TEST(McapBad, TruncatedZstdFileAtManyPoints) {
  const Bytes file = read_file(kRefDir / kRefFiles[1]);
  auto full = open_mcap_bytes(file, "full");
  const auto reference = read_all(*full);
  std::size_t refused = 0, clean = 0;
  for (std::size_t cut = 0; cut < file.size(); cut += 997) {
    SCOPED_TRACE(cut);
    const Bytes head(file.begin(), file.begin() + static_cast<long>(cut));
    // As cut: no final magic, refused at open.
    expect_bag_error([&] { read_through(head, "cut.mcap"); }, "cut.mcap", "");
    // Closed again with a Footer and no summary: the scan meets the cut record, or (cut between
    // records) reads the messages before it.
    if (cut < 8) continue;
    try {
      auto reader = open_mcap_bytes(closed(head), "closed.mcap");
      const auto got = read_all(*reader);
      ASSERT_LE(got.size(), reference.size());
      EXPECT_TRUE(std::equal(got.begin(), got.end(), reference.begin()));
      ++clean;
    } catch (const BagError& e) {
      EXPECT_NE(std::string(e.what()).find("closed.mcap"), std::string::npos);
      ++refused;
    }
  }
  EXPECT_GT(refused, 0u);
}

TEST(McapBad, CorruptChunkCrc) {
  TempDir dir;
  Bytes file = read_file(kRefDir / kRefFiles[0]);
  file[1000] ^= 0x01;  // inside the first chunk's (stored) records
  const fs::path path = dir.path() / "crc.mcap";
  write_file(path, file);
  auto reader = open_mcap(path);  // through the summary: chunks are read only by next()
  expect_bag_error([&] { read_all(*reader); }, path.string(), "chunk CRC mismatch");
  McapOptions scan;
  scan.use_summary = false;
  expect_bag_error([&] { open_mcap(path, scan); }, path.string(), "chunk CRC mismatch");
  // In a zstd chunk the flip breaks the frame or the CRC: either way the chunk is refused.
  Bytes zstd = read_file(kRefDir / kRefFiles[1]);
  zstd[5000] ^= 0x10;
  expect_bag_error([&] { read_through(zstd, "zstd.mcap"); }, "zstd.mcap", "at offset 45: chunk");
}

TEST(McapBad, DataSectionCrc) {
  Bytes file = read_file(kRefDir / kRefFiles[0]);
  file[286637 + 9 + 6] ^= 0x01;  // in the first MessageIndex record, which only the scan reads
  McapOptions scan;
  scan.use_summary = false;
  expect_bag_error([&] { read_through(file, "data.mcap", scan); }, "data.mcap",
                   "data section CRC mismatch");
  auto reader = open_mcap_bytes(file, "data.mcap");
  EXPECT_EQ(read_all(*reader).size(), 480u);
}

TEST(McapBad, RecordLengthPastTheEnd) {
  const Bytes reference = read_file(kRefDir / kRefFiles[0]);
  Bytes file = reference;
  const std::uint64_t huge = std::uint64_t{1} << 40;
  std::memcpy(file.data() + 45 + 1, &huge, 8);  // the first Chunk record's length
  McapOptions scan;
  scan.use_summary = false;
  expect_bag_error([&] { read_through(file, "long.mcap", scan); }, "long.mcap",
                   "Chunk record of length 1099511627776 runs past the end of its section");
  // Through the summary the chunk index no longer matches the record it points at.
  expect_bag_error([&] { read_through(file, "long.mcap"); }, "long.mcap", "a wrong chunk index");

  McapBuilder builder;
  builder.add(declarations());
  Bytes message = message_record({1, 5, payload(5, 10)});
  std::memcpy(message.data() + 1, &huge, 8);
  builder.add(message);
  expect_bag_error([&] { read_through(builder.finish(), "msg.mcap"); }, "msg.mcap", "runs past");

  McapBuilder strings;  // a topic string longer than its Channel record
  Bytes channel = channel_record(1, 0, "/a", "cdr");
  const std::uint32_t long_topic = 1000;
  std::memcpy(channel.data() + 9 + 4, &long_topic, 4);
  strings.add(channel);
  expect_bag_error([&] { read_through(strings.finish(), "str.mcap"); }, "str.mcap",
                   "field topic (1000 bytes) runs past the record's end");
}

TEST(McapBad, WrongMagic) {
  Bytes file = read_file(kRefDir / kRefFiles[1]);
  file[1] = 'X';
  expect_bag_error([&] { read_through(file, "start.mcap"); }, "start.mcap", "MCAP magic");
  file = read_file(kRefDir / kRefFiles[1]);
  file[file.size() - 1] = 0;
  expect_bag_error([&] { read_through(file, "end.mcap"); }, "end.mcap", "MCAP magic at the end");
  expect_bag_error([&] { read_through(Bytes(10, 0), "tiny.mcap"); }, "tiny.mcap", "too short");
}

TEST(McapBad, UnknownCompression) {
  for (const bool summary : {true, false}) {
    McapBuilder builder;
    builder.chunk(declarations(), {{1, 5, payload(5, 10)}}, "brotli");
    const Bytes decl = declarations();
    expect_bag_error([&] { read_through(builder.finish(summary ? &decl : nullptr), "br.mcap"); },
                     "br.mcap", "unsupported chunk compression \"brotli\"");
  }
}

TEST(McapBad, MessageOnUndeclaredChannel) {
  for (const bool summary : {true, false}) {
    McapBuilder builder;
    builder.chunk(declarations(), {{1, 5, payload(5, 10)}, {7, 6, payload(6, 10)}}, "lz4");
    const Bytes decl = declarations();
    expect_bag_error([&] { read_through(builder.finish(summary ? &decl : nullptr), "ch.mcap"); },
                     "ch.mcap", "a message on channel 7");
  }
  McapBuilder loose;
  loose.add(declarations());
  loose.loose({9, 6, payload(6, 10)});
  expect_bag_error([&] { read_through(loose.finish(), "loose.mcap"); }, "loose.mcap",
                   "a message on channel 9, which no Channel record before it declares");
}

TEST(McapBad, UnsupportedMessageEncoding) {
  McapBuilder builder;
  builder.add(channel_record(3, 0, "/diagnostics", "json"));
  try {
    read_through(builder.finish(), "json.mcap");
    ADD_FAILURE() << "json accepted";
  } catch (const BagError& e) {
    EXPECT_EQ(e.file(), "json.mcap");
    EXPECT_EQ(e.topic(), "/diagnostics");
    EXPECT_NE(std::string(e.what()).find("\"json\""), std::string::npos) << e.what();
  }
}

TEST(McapBad, WrongUncompressedSize) {
  const std::vector<TestMessage> messages = {{1, 5, payload(5, 100)}};
  McapBuilder huge;  // a size no reader should allocate
  huge.chunk(declarations(), messages, "lz4", std::uint64_t{1} << 40);
  expect_bag_error([&] { read_through(huge.finish(), "huge.mcap"); }, "huge.mcap",
                   "1099511627776 bytes uncompressed is larger than");
  for (const char* compression : {"lz4", "zstd", ""}) {
    SCOPED_TRACE(compression);
    const std::uint64_t raw = declarations().size() + message_record(messages[0]).size();
    for (const std::uint64_t stated : {raw - 1, raw + 1}) {
      McapBuilder builder;
      builder.chunk(declarations(), messages, compression, stated);
      expect_bag_error([&] { read_through(builder.finish(), "size.mcap"); }, "size.mcap",
                       "uncompressed_size");
    }
  }
}

TEST(McapBad, SummaryWithWrongChunkStartTime) {
  McapBuilder builder;
  builder.index_start_error = 1000;
  builder.chunk(declarations(), {{1, 5, payload(5, 10)}, {2, 8, payload(8, 10)}}, "lz4");
  const Bytes decl = declarations();
  const Bytes file = builder.finish(&decl);
  expect_bag_error([&] { read_through(file, "lie.mcap"); }, "lie.mcap",
                   "earlier than the chunk's indexed start 1005");
  McapOptions scan;
  scan.use_summary = false;
  auto reader = open_mcap_bytes(file, "lie.mcap", scan);
  EXPECT_EQ(read_all(*reader).size(), 2u);
}

TEST(McapBad, RandomByteFlipsNeverCrash) {
  const Bytes reference = read_file(kRefDir / kRefFiles[1]);
  std::uint64_t state = 0x9E3779B97F4A7C15ull;  // a fixed LCG: the same flips every run
  std::size_t refused = 0;
  for (int trial = 0; trial < 300; ++trial) {
    Bytes file = reference;
    for (int flip = 0; flip < 1 + trial % 4; ++flip) {
      state = state * 6364136223846793005ull + 1442695040888963407ull;
      file[(state >> 33) % file.size()] ^= static_cast<std::uint8_t>(1u << ((state >> 20) % 8));
    }
    for (const bool use_summary : {true, false}) {
      McapOptions options;
      options.use_summary = use_summary;
      options.max_memory_bytes = 16u << 20;
      try {
        read_through(file, "flip.mcap", options);
      } catch (const BagError& e) {
        EXPECT_NE(std::string(e.what()).find("flip.mcap"), std::string::npos);
        ++refused;
      }
    }
  }
  EXPECT_GT(refused, 0u);
}

}  // namespace
}  // namespace colrio::bag
