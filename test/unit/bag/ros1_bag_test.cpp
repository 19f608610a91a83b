// ROS 1 bag reader against the fixtures that make_ros1_fixtures.py wrote with python3-rosbag
// (expected.json records what was written), and against damaged copies of them.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/bag_reader.hpp"
#include "colrio/bag/ros1_bag.hpp"
#include "colrio/bag/ros1_wire.hpp"

namespace colrio::bag {
namespace {

using Bytes = std::vector<std::uint8_t>;
using nlohmann::json;

const std::filesystem::path kData =
    std::filesystem::path(COLRIO_SOURCE_DIR) / "test/unit/bag/data/ros1";
const char* const kCompressed[] = {"s3e_none.bag", "s3e_bz2.bag", "s3e_lz4.bag"};

const json& expected() {
  static const json j = [] {
    std::ifstream in(kData / "expected.json");
    return json::parse(in);
  }();
  return j;
}

Bytes file_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return Bytes(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

/// The checksum the fixture script records for every message body.
std::string fnv1a64(const Bytes& data) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (std::uint8_t b : data) h = (h ^ b) * 0x100000001b3ull;
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(h));
  return text;
}

std::string hex(const Bytes& data) {
  std::string out;
  char two[3];
  for (std::uint8_t b : data) {
    std::snprintf(two, sizeof two, "%02x", b);
    out += two;
  }
  return out;
}

std::uint32_t load_u32(const Bytes& b, std::size_t at) {
  std::uint32_t v;
  std::memcpy(&v, b.data() + at, 4);
  return v;
}

void store_u32(Bytes& b, std::size_t at, std::uint32_t v) { std::memcpy(b.data() + at, &v, 4); }

/// A damaged copy of a fixture, removed when it goes out of scope.
class TempBag {
 public:
  explicit TempBag(const Bytes& bytes) {
    static int counter = 0;
    const std::string name = "ros1_bag_test_" + std::to_string(::getpid()) + "_" +
                             std::to_string(counter++) + ".bag";
    path_ = std::filesystem::path(::testing::TempDir()) / name;
    std::ofstream(path_, std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes.data()),
               static_cast<std::streamsize>(bytes.size()));
  }
  ~TempBag() { std::filesystem::remove(path_); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

std::vector<BagMessage> read_all(BagReader& reader) {
  std::vector<BagMessage> out;
  BagMessage message;
  while (reader.next(message)) out.push_back(message);
  return out;
}

/// Opens and reads the whole bag; returns the error text, or "" when it read cleanly.
std::string read_error(const std::filesystem::path& path) {
  try {
    auto reader = open_ros1_bag(path);
    read_all(*reader);
    return "";
  } catch (const BagError& e) {
    return e.what();
  }
}

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

/// Offset of the first byte of the data of the chunk record at `chunk_pos`.
std::size_t chunk_data_begin(const Bytes& bag, std::size_t chunk_pos) {
  return chunk_pos + 8 + load_u32(bag, chunk_pos);
}

TEST(Ros1BagTest, TopicsAndTimesComeFromTheIndex) {
  const json& e = expected();
  for (const char* name : kCompressed) {
    SCOPED_TRACE(name);
    auto reader = open_ros1_bag(kData / name);
    ASSERT_EQ(reader->topics().size(), e["topics"].size());
    for (std::size_t i = 0; i < reader->topics().size(); ++i) {
      const TopicInfo& topic = reader->topics()[i];
      EXPECT_EQ(topic.name, e["topics"][i]["name"]);
      EXPECT_EQ(topic.type, e["topics"][i]["ros2_type"]);
      EXPECT_EQ(topic.serialization, Serialization::Ros1);
      EXPECT_EQ(topic.message_count, e["topics"][i]["message_count"].get<std::uint64_t>());
    }
    EXPECT_EQ(reader->start_time_ns(), e["start_ns"].get<std::int64_t>());
    EXPECT_EQ(reader->end_time_ns(), e["end_ns"].get<std::int64_t>());
    EXPECT_EQ(reader->path(), kData / name);
  }
}

TEST(Ros1BagTest, EveryCompressionGivesEveryMessageInReceiveOrder) {
  const json& e = expected();
  const json& order = e["receive_order"];
  for (const char* name : kCompressed) {
    SCOPED_TRACE(name);
    auto reader = open_ros1_bag(kData / name);
    const auto messages = read_all(*reader);
    ASSERT_EQ(messages.size(), order.size());
    std::vector<std::uint64_t> seen(reader->topics().size(), 0);
    for (std::size_t i = 0; i < messages.size(); ++i) {
      SCOPED_TRACE("message " + std::to_string(i));
      EXPECT_EQ(messages[i].topic, order[i]["topic"].get<std::size_t>());
      EXPECT_EQ(messages[i].receive_time_ns, order[i]["receive_ns"].get<std::int64_t>());
      EXPECT_EQ(messages[i].data.size(), order[i]["bytes"].get<std::size_t>());
      EXPECT_EQ(fnv1a64(messages[i].data), order[i]["fnv1a64"]);
      EXPECT_EQ(messages[i].index, seen[messages[i].topic]++);
    }
    for (std::size_t t = 0; t < seen.size(); ++t) {
      EXPECT_EQ(seen[t], reader->topics()[t].message_count);
    }
  }
}

TEST(Ros1BagTest, FirstMessageOfEachTopicHasTheRecordedBytes) {
  const json& e = expected();
  auto reader = open_ros1_bag(kData / "s3e_bz2.bag");
  std::vector<bool> done(reader->topics().size(), false);
  BagMessage message;
  while (reader->next(message)) {
    if (done[message.topic]) continue;
    done[message.topic] = true;
    const json& topic = e["topics"][message.topic];
    EXPECT_EQ(message.index, 0u);
    EXPECT_EQ(message.receive_time_ns, topic["first_receive_ns"].get<std::int64_t>());
    EXPECT_EQ(message.data.size(), topic["first_message_bytes"].get<std::size_t>());
    EXPECT_EQ(hex(message.data), topic["first_message_hex"]);
  }
  EXPECT_EQ(std::count(done.begin(), done.end(), true), 3);
}

/// The bytes are ROS 1 serialisation: a std_msgs/Header leads, and the UWB array reads back whole.
TEST(Ros1BagTest, FirstMessagesDecodeAsWritten) {
  const json& e = expected();
  auto reader = open_ros1_bag(kData / "s3e_lz4.bag");
  BagMessage message;
  std::vector<bool> done(reader->topics().size(), false);
  while (reader->next(message)) {
    if (done[message.topic]) continue;
    done[message.topic] = true;
    const json& first = e["topics"][message.topic]["first_message"];
    Ros1Reader in(message.data.data(), message.data.size());
    if (first.contains("header")) {
      EXPECT_EQ(in.read<std::uint32_t>(), first["header"]["seq"].get<std::uint32_t>());
      EXPECT_EQ(in.read<std::uint32_t>(), first["header"]["sec"].get<std::uint32_t>());
      EXPECT_EQ(in.read<std::uint32_t>(), first["header"]["nsec"].get<std::uint32_t>());
      EXPECT_EQ(in.read_string(), first["header"]["frame_id"]);
      continue;
    }
    const std::uint32_t dims = in.read_length(12);
    ASSERT_EQ(dims, first["dim"].size());
    for (std::uint32_t d = 0; d < dims; ++d) {
      EXPECT_EQ(in.read_string(), first["dim"][d]["label"]);
      EXPECT_EQ(in.read<std::uint32_t>(), first["dim"][d]["size"].get<std::uint32_t>());
      EXPECT_EQ(in.read<std::uint32_t>(), first["dim"][d]["stride"].get<std::uint32_t>());
    }
    EXPECT_EQ(in.read<std::uint32_t>(), first["data_offset"].get<std::uint32_t>());
    std::vector<double> data(in.read_length(8));
    in.read_array(data.data(), data.size());
    EXPECT_EQ(data, first["data"].get<std::vector<double>>());
    EXPECT_EQ(in.remaining(), 0u);
  }
}

TEST(Ros1BagTest, SelectKeepsOnlyThoseTopicsInOrder) {
  const json& order = expected()["receive_order"];
  auto reader = open_ros1_bag(kData / "s3e_lz4.bag");
  const std::size_t imu = static_cast<std::size_t>(reader->find_topic("/Alpha/imu/data"));
  const std::size_t uwb =
      static_cast<std::size_t>(reader->find_topic("/Alpha/nlink_linktrack_nodeframe2"));
  reader->select({"/Alpha/nlink_linktrack_nodeframe2", "/Alpha/imu/data"});
  std::vector<json> want;
  for (const json& m : order) {
    if (m["topic"] == imu || m["topic"] == uwb) want.push_back(m);
  }
  const auto messages = read_all(*reader);
  ASSERT_EQ(messages.size(), want.size());
  std::uint64_t imu_index = 0, uwb_index = 0;
  for (std::size_t i = 0; i < messages.size(); ++i) {
    EXPECT_EQ(messages[i].topic, want[i]["topic"].get<std::size_t>());
    EXPECT_EQ(messages[i].receive_time_ns, want[i]["receive_ns"].get<std::int64_t>());
    EXPECT_EQ(fnv1a64(messages[i].data), want[i]["fnv1a64"]);
    EXPECT_EQ(messages[i].index, messages[i].topic == imu ? imu_index++ : uwb_index++);
  }
  EXPECT_THROW(reader->select({}), BagError);  // after next()
}

TEST(Ros1BagTest, SelectRefusesAnUnknownTopic) {
  auto reader = open_ros1_bag(kData / "s3e_none.bag");
  try {
    reader->select({"/Alpha/imu/data", "/no/such/topic"});
    FAIL() << "select accepted an unknown topic";
  } catch (const BagError& e) {
    EXPECT_TRUE(contains(e.what(), "/no/such/topic")) << e.what();
    EXPECT_TRUE(contains(e.what(), (kData / "s3e_none.bag").string())) << e.what();
  }
}

TEST(Ros1BagTest, OpenBagDispatchesOnTheExtension) {
  auto reader = open_bag(kData / "s3e_bz2.bag");
  EXPECT_EQ(reader->topics().size(), expected()["topics"].size());
  EXPECT_EQ(read_all(*reader).size(), expected()["message_count"].get<std::size_t>());
}

TEST(Ros1BagTest, EmptyBagHasNoTopicsAndNoMessages) {
  auto reader = open_ros1_bag(kData / "empty.bag");
  EXPECT_TRUE(reader->topics().empty());
  EXPECT_EQ(reader->start_time_ns(), 0);
  EXPECT_EQ(reader->end_time_ns(), 0);
  BagMessage message;
  EXPECT_FALSE(reader->next(message));
}

TEST(Ros1BagTest, TwoConnectionsOnOneTopicAreOneTopic) {
  const json& e = expected()["two_connections"];
  ASSERT_EQ(e["connections"].size(), 3u);  // the fixture really has two connections on one topic
  ASSERT_EQ(e["connections"][0]["topic"], e["connections"][2]["topic"]);
  auto reader = open_ros1_bag(kData / e["path"].get<std::string>());
  ASSERT_EQ(reader->topics().size(), e["topics"].size());
  for (std::size_t i = 0; i < e["topics"].size(); ++i) {
    EXPECT_EQ(reader->topics()[i].name, e["topics"][i]["name"]);
    EXPECT_EQ(reader->topics()[i].type, e["topics"][i]["ros2_type"]);
    EXPECT_EQ(reader->topics()[i].message_count,
              e["topics"][i]["message_count"].get<std::uint64_t>());
  }
  const auto messages = read_all(*reader);
  ASSERT_EQ(messages.size(), e["receive_order"].size());
  std::vector<std::uint64_t> seen(2, 0);
  for (std::size_t i = 0; i < messages.size(); ++i) {
    EXPECT_EQ(messages[i].topic, e["receive_order"][i]["topic"].get<std::size_t>());
    EXPECT_EQ(messages[i].receive_time_ns, e["receive_order"][i]["receive_ns"].get<std::int64_t>());
    EXPECT_EQ(fnv1a64(messages[i].data), e["receive_order"][i]["fnv1a64"]);
    EXPECT_EQ(messages[i].index, seen[messages[i].topic]++);
  }
}

TEST(Ros1BagTest, OneTopicWithTwoTypesIsRefused) {
  const json& e = expected()["type_clash"];
  const auto path = kData / e["path"].get<std::string>();
  const std::string error = read_error(path);
  EXPECT_TRUE(contains(error, path.string())) << error;
  EXPECT_TRUE(contains(error, e["topic"].get<std::string>())) << error;
  EXPECT_TRUE(contains(error, e["connections"][0]["type"].get<std::string>())) << error;
  EXPECT_TRUE(contains(error, e["connections"][1]["type"].get<std::string>())) << error;
}

TEST(Ros1BagTest, UnindexedBagSaysToReindex) {
  const auto path = kData / expected()["unindexed"]["path"].get<std::string>();
  const std::string error = read_error(path);
  EXPECT_TRUE(contains(error, path.string())) << error;
  EXPECT_TRUE(contains(error, "rosbag reindex")) << error;
}

TEST(Ros1BagTest, WrongMagicAndOtherVersionsAreRefused) {
  Bytes bag = file_bytes(kData / "s3e_none.bag");
  std::memcpy(bag.data(), "#ROSBAG V1.2\n", 13);
  const TempBag old_version(bag);
  std::string error = read_error(old_version.path());
  EXPECT_TRUE(contains(error, old_version.path().string())) << error;
  EXPECT_TRUE(contains(error, "version 1.2 is not supported")) << error;

  std::memcpy(bag.data(), "#!/bin/sh\nexit", 13);
  const TempBag not_a_bag(bag);
  error = read_error(not_a_bag.path());
  EXPECT_TRUE(contains(error, not_a_bag.path().string())) << error;
  EXPECT_TRUE(contains(error, "not a ROS 1 bag")) << error;

  error = read_error(kData / "no_such_file.bag");
  EXPECT_TRUE(contains(error, (kData / "no_such_file.bag").string())) << error;
}

TEST(Ros1BagTest, HeaderFieldLongerThanItsRecordIsRefused) {
  Bytes bag = file_bytes(kData / "s3e_none.bag");
  store_u32(bag, 13 + 4, load_u32(bag, 13) + 1);  // bag header record: its first field's length
  const TempBag bad_header(bag);
  std::string error = read_error(bad_header.path());
  EXPECT_TRUE(contains(error, bad_header.path().string())) << error;
  EXPECT_TRUE(contains(error, "runs past the header's end")) << error;

  // The same inside the first uncompressed chunk: its first record's first header field.
  bag = file_bytes(kData / "s3e_none.bag");
  const std::size_t chunk = expected()["bags"][0]["chunks"][0]["pos"].get<std::size_t>();
  const std::size_t first_record = chunk_data_begin(bag, chunk);
  store_u32(bag, first_record + 4, 0x7fffffff);
  const TempBag bad_chunk(bag);
  auto reader = open_ros1_bag(bad_chunk.path());  // the index is intact
  BagMessage message;
  try {
    reader->next(message);
    FAIL() << "a corrupt record header was accepted";
  } catch (const BagError& e) {
    EXPECT_TRUE(contains(e.what(), bad_chunk.path().string())) << e.what();
    EXPECT_TRUE(contains(e.what(), "chunk at offset " + std::to_string(chunk))) << e.what();
  }
}

/// Overwrites the middle of the first chunk's compressed data: reading must fail with the codec's
/// error.
void expect_corrupt_chunk_refused(const char* name, std::size_t bag_number, const char* codec) {
  SCOPED_TRACE(name);
  Bytes bag = file_bytes(kData / name);
  const std::size_t chunk =
      expected()["bags"][bag_number]["chunks"][0]["pos"].get<std::size_t>();
  const std::size_t data = chunk_data_begin(bag, chunk);
  const std::size_t data_size = load_u32(bag, data - 4);
  ASSERT_GT(data_size, 64u);
  for (std::size_t i = data_size / 2; i < data_size / 2 + 32; ++i) bag[data + i] = 0xA5;
  const TempBag corrupt(bag);
  const std::string error = read_error(corrupt.path());
  EXPECT_TRUE(contains(error, corrupt.path().string())) << error;
  EXPECT_TRUE(contains(error, std::string(codec) + " chunk does not decompress")) << error;
}

TEST(Ros1BagTest, CorruptCompressedChunksAreRefused) {
  expect_corrupt_chunk_refused("s3e_bz2.bag", 1, "bz2");
  expect_corrupt_chunk_refused("s3e_lz4.bag", 2, "lz4");
}

TEST(Ros1BagTest, ChunkOfAnotherSizeThanDeclaredIsRefused) {
  for (std::size_t b = 0; b < 3; ++b) {
    SCOPED_TRACE(kCompressed[b]);
    Bytes bag = file_bytes(kData / kCompressed[b]);
    const std::size_t chunk = expected()["bags"][b]["chunks"][0]["pos"].get<std::size_t>();
    const std::size_t header_end = chunk_data_begin(bag, chunk) - 4;
    const auto begin = bag.begin() + static_cast<long>(chunk + 4);
    const auto end = bag.begin() + static_cast<long>(header_end);
    const std::string field = "size=";
    const auto at = std::search(begin, end, field.begin(), field.end());
    ASSERT_NE(at, end);
    const std::size_t value = static_cast<std::size_t>(at - bag.begin()) + field.size();
    store_u32(bag, value, load_u32(bag, value) + 1);
    const TempBag wrong_size(bag);
    const std::string error = read_error(wrong_size.path());
    EXPECT_TRUE(contains(error, wrong_size.path().string())) << error;
    EXPECT_TRUE(contains(error, "bytes its header declares")) << error;
  }
}

/// Every truncation loses the end of the index, so every one must be refused, by a BagError.
TEST(Ros1BagTest, TruncatedAtEvery97thByteIsRefused) {
  for (const char* name : {"s3e_none.bag", "s3e_bz2.bag", "s3e_lz4.bag", "two_connections.bag"}) {
    SCOPED_TRACE(name);
    const Bytes bag = file_bytes(kData / name);
    for (std::size_t size = 0; size < bag.size(); size += 97) {
      const TempBag cut(Bytes(bag.begin(), bag.begin() + static_cast<long>(size)));
      const std::string error = read_error(cut.path());
      EXPECT_TRUE(contains(error, cut.path().string())) << "cut at " << size << ": " << error;
    }
  }
}

/// Flipped bytes anywhere: a BagError or a clean read (a flip inside an uncompressed body is
/// undetectable, ROS 1 bags have no checksums), never a crash, a hang or another exception.
TEST(Ros1BagTest, FlippedBytesEndInABagErrorOrACleanRead) {
  for (const char* name : kCompressed) {
    SCOPED_TRACE(name);
    const Bytes bag = file_bytes(kData / name);
    std::size_t refused = 0, tried = 0;
    for (std::size_t at = 5; at < bag.size(); at += 97, ++tried) {
      Bytes damaged = bag;
      damaged[at] ^= 0xff;
      const TempBag flipped(damaged);
      const std::string error = read_error(flipped.path());
      if (!error.empty()) {
        ++refused;
        EXPECT_TRUE(contains(error, flipped.path().string())) << error;
      }
    }
    EXPECT_GT(refused, 0u) << "of " << tried;
  }
}

TEST(Ros1BagTest, Ros2TypeNames) {
  EXPECT_EQ(ros2_type_name("sensor_msgs/Imu"), "sensor_msgs/msg/Imu");
  EXPECT_EQ(ros2_type_name("sensor_msgs/PointCloud2"), "sensor_msgs/msg/PointCloud2");
  EXPECT_EQ(ros2_type_name("sensor_msgs/NavSatFix"), "sensor_msgs/msg/NavSatFix");
  EXPECT_EQ(ros2_type_name("std_msgs/Float64MultiArray"), "std_msgs/msg/Float64MultiArray");
  EXPECT_EQ(ros2_type_name("velodyne_msgs/VelodyneScan"), "velodyne_msgs/msg/VelodyneScan");
  EXPECT_EQ(ros2_type_name("nlink_parser/LinktrackNodeframe2"),
            "nlink_parser/msg/LinktrackNodeframe2");
  for (const char* bad : {"", "Imu", "/Imu", "sensor_msgs/", "sensor_msgs/msg/Imu"}) {
    EXPECT_FALSE(ros2_type_name(bad).has_value()) << bad;
  }
}

}  // namespace
}  // namespace colrio::bag
