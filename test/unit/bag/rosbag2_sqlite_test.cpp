// rosbag2 sqlite3 reader: the s3e_layout reference bag (values from its expected.json), bags of
// the Foxy and Jazzy schemas built here with the sqlite3 C API, and broken files.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include "../../temp_dir.hpp"
#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/rosbag2_sqlite.hpp"

namespace colrio::bag {
namespace {

namespace fs = std::filesystem;

const fs::path kS3eDir = fs::path(COLRIO_SHARED_DATA) / "rosbag2" / "s3e_layout";
const fs::path kS3eDb3 = kS3eDir / "s3e_layout_0.db3";

nlohmann::json expected_json() {
  std::ifstream in(kS3eDir / "expected.json");
  return nlohmann::json::parse(in);
}

std::string hex_head(const std::vector<std::uint8_t>& data, std::size_t n) {
  std::string hex;
  char byte[3];
  for (std::size_t i = 0; i < std::min(n, data.size()); ++i) {
    std::snprintf(byte, sizeof byte, "%02x", data[i]);
    hex += byte;
  }
  return hex;
}

struct Row {
  std::int64_t id, topic_id, timestamp;
  std::vector<std::uint8_t> data;
};

// Writes a .db3: `schema` (table statements and topic rows as SQL), then `rows`.
void write_db3(const fs::path& file, const std::string& schema, const std::vector<Row>& rows) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(file.c_str(), &db), SQLITE_OK);
  char* error = nullptr;
  // As rosbag2 writes: no fsync per statement, which would make the fixtures slow.
  ASSERT_EQ(sqlite3_exec(db, "PRAGMA synchronous=OFF; PRAGMA journal_mode=MEMORY;", nullptr, nullptr, &error),
            SQLITE_OK) << error;
  ASSERT_EQ(sqlite3_exec(db, schema.c_str(), nullptr, nullptr, &error), SQLITE_OK) << error;
  sqlite3_stmt* insert = nullptr;
  if (!rows.empty()) {
    ASSERT_EQ(sqlite3_prepare_v2(db, "INSERT INTO messages VALUES (?1, ?2, ?3, ?4)", -1, &insert, nullptr),
              SQLITE_OK);
  }
  for (const Row& row : rows) {
    sqlite3_bind_int64(insert, 1, row.id);
    sqlite3_bind_int64(insert, 2, row.topic_id);
    sqlite3_bind_int64(insert, 3, row.timestamp);
    if (row.data.empty()) {
      sqlite3_bind_zeroblob(insert, 4, 0);  // bind_blob of no bytes would bind NULL
    } else {
      sqlite3_bind_blob(insert, 4, row.data.data(), static_cast<int>(row.data.size()), SQLITE_TRANSIENT);
    }
    ASSERT_EQ(sqlite3_step(insert), SQLITE_DONE) << sqlite3_errmsg(db);
    sqlite3_reset(insert);
  }
  sqlite3_finalize(insert);
  ASSERT_EQ(sqlite3_close(db), SQLITE_OK);
}

const char* kMessagesTable =
    "CREATE TABLE messages(id INTEGER PRIMARY KEY,topic_id INTEGER NOT NULL,timestamp INTEGER NOT NULL, "
    "data BLOB NOT NULL);";
const char* kTimestampIndex = "CREATE INDEX timestamp_idx ON messages (timestamp ASC);";
const char* kHumbleTables =
    "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY,ros_distro TEXT NOT NULL);"
    "INSERT INTO schema VALUES (3, 'humble');"
    "CREATE TABLE metadata(id INTEGER PRIMARY KEY,metadata_version INTEGER NOT NULL,metadata TEXT NOT NULL);"
    "CREATE TABLE topics(id INTEGER PRIMARY KEY,name TEXT NOT NULL,type TEXT NOT NULL,"
    "serialization_format TEXT NOT NULL,offered_qos_profiles TEXT NOT NULL);";

std::string humble_schema(const std::string& topic_rows) {
  return std::string(kHumbleTables) + kMessagesTable + kTimestampIndex + topic_rows;
}

// Everything a reader yields, with the body's first byte standing for the body.
struct Seen {
  std::size_t topic;
  std::int64_t time;
  std::uint64_t index;
  std::size_t size;
  int first_byte;
  bool operator==(const Seen& o) const {
    return std::tie(topic, time, index, size, first_byte) ==
           std::tie(o.topic, o.time, o.index, o.size, o.first_byte);
  }
};
std::ostream& operator<<(std::ostream& out, const Seen& s) {
  return out << "{topic " << s.topic << ", t " << s.time << ", index " << s.index << ", " << s.size
             << " bytes, first " << s.first_byte << "}";
}

std::vector<Seen> drain(BagReader& reader) {
  std::vector<Seen> seen;
  BagMessage message;
  while (reader.next(message)) {
    seen.push_back({message.topic, message.receive_time_ns, message.index, message.data.size(),
                    message.data.empty() ? -1 : message.data[0]});
  }
  return seen;
}

class Rosbag2Sqlite : public ::testing::Test {
 protected:

  // Opening and reading `file` to the end throws a BagError naming it; returns its text.
  static std::string error_reading(const fs::path& file) {
    try {
      auto reader = open_rosbag2_sqlite(file);
      drain(*reader);
    } catch (const BagError& e) {
      EXPECT_NE(std::string(e.what()).find(file.string()), std::string::npos) << e.what();
      EXPECT_EQ(e.file(), file.string());
      return e.what();
    }
    ADD_FAILURE() << file << " read without a BagError";
    return {};
  }

  const test::TempDir tmp_{"colrio_rosbag2_sqlite"};
  const fs::path dir_ = tmp_.path();
};

TEST_F(Rosbag2Sqlite, S3eTopicsInIdOrderWithTypesAndCounts) {
  const auto expected = expected_json();
  auto reader = open_rosbag2_sqlite(kS3eDb3);
  EXPECT_EQ(reader->path(), kS3eDb3);
  const auto& topics = reader->topics();
  ASSERT_EQ(topics.size(), expected["topics"].size());
  for (std::size_t i = 0; i < topics.size(); ++i) {
    const auto& want = expected["topics"][i];
    EXPECT_EQ(topics[i].name, want["name"].get<std::string>());
    EXPECT_EQ(topics[i].type, want["type"].get<std::string>());
    EXPECT_EQ(topics[i].serialization, Serialization::Cdr);
    EXPECT_EQ(topics[i].message_count, want["message_count"].get<std::uint64_t>());
  }
  EXPECT_EQ(reader->start_time_ns(), expected["first_timestamp_ns"].get<std::int64_t>());
  EXPECT_EQ(reader->end_time_ns(), expected["last_timestamp_ns"].get<std::int64_t>());
}

// Per topic: count, first and last timestamps, first blob size and head, total bytes.
TEST_F(Rosbag2Sqlite, S3eMessagesMatchExpectedJsonPerTopic) {
  const auto expected = expected_json();
  auto reader = open_rosbag2_sqlite(kS3eDb3);
  const std::size_t n = reader->topics().size();
  std::vector<std::uint64_t> count(n, 0), total(n, 0);
  std::vector<std::int64_t> first(n, -1), last(n, -1);
  std::vector<std::string> head(n);
  std::vector<std::size_t> first_size(n, 0);
  BagMessage message;
  std::uint64_t messages = 0;
  while (reader->next(message)) {
    const std::size_t t = message.topic;
    ASSERT_LT(t, n);
    EXPECT_EQ(message.index, count[t]);
    if (count[t]++ == 0) {
      first[t] = message.receive_time_ns;
      head[t] = hex_head(message.data, 16);
      first_size[t] = message.data.size();
    }
    last[t] = message.receive_time_ns;
    total[t] += message.data.size();
    ++messages;
  }
  EXPECT_EQ(messages, expected["message_count"].get<std::uint64_t>());
  for (std::size_t t = 0; t < n; ++t) {
    const auto& want = expected["topics"][t];
    SCOPED_TRACE(want["name"].get<std::string>());
    EXPECT_EQ(count[t], want["message_count"].get<std::uint64_t>());
    EXPECT_EQ(first[t], want["first_timestamp_ns"].get<std::int64_t>());
    EXPECT_EQ(last[t], want["last_timestamp_ns"].get<std::int64_t>());
    EXPECT_EQ(first_size[t], want["first_blob_bytes"].get<std::size_t>());
    EXPECT_EQ(head[t], want["first_blob_head_hex"].get<std::string>());
    EXPECT_EQ(total[t], want["total_blob_bytes"].get<std::uint64_t>());
  }
}

// expected.json: every topic is periodic from its first to its last timestamp, and the messages
// are in receive-time order with ties in topic order. The whole sequence follows from that.
TEST_F(Rosbag2Sqlite, S3eGlobalOrderAndTiesAsExpectedJsonStates) {
  const auto expected = expected_json();
  std::vector<std::tuple<std::int64_t, std::size_t, std::uint64_t>> want;  // (time, topic, index)
  for (std::size_t t = 0; t < expected["topics"].size(); ++t) {
    const auto& topic = expected["topics"][t];
    const auto n = topic["message_count"].get<std::int64_t>();
    const auto t0 = topic["first_timestamp_ns"].get<std::int64_t>();
    const auto t1 = topic["last_timestamp_ns"].get<std::int64_t>();
    const std::int64_t period = (t1 - t0) / (n - 1);
    ASSERT_EQ(t0 + (n - 1) * period, t1);
    ASSERT_EQ(period, 1000000000 / topic["rate_hz"].get<std::int64_t>());
    for (std::int64_t k = 0; k < n; ++k) want.emplace_back(t0 + k * period, t, k);
  }
  std::sort(want.begin(), want.end());
  auto reader = open_rosbag2_sqlite(kS3eDb3);
  std::vector<std::tuple<std::int64_t, std::size_t, std::uint64_t>> got;
  BagMessage message;
  while (reader->next(message)) got.emplace_back(message.receive_time_ns, message.topic, message.index);
  EXPECT_EQ(got, want);
  EXPECT_FALSE(reader->next(message)) << "the stream stays at its end";
}

TEST_F(Rosbag2Sqlite, S3eSelectOneTopicGivesExactlyItsMessages) {
  const auto expected = expected_json();
  auto reader = open_rosbag2_sqlite(kS3eDb3);
  const auto& want = expected["topics"][4];  // /Bob/imu/data
  reader->select({want["name"].get<std::string>()});
  const auto seen = drain(*reader);
  ASSERT_EQ(seen.size(), want["message_count"].get<std::size_t>());
  std::uint64_t total = 0;
  for (std::size_t i = 0; i < seen.size(); ++i) {
    EXPECT_EQ(seen[i].topic, 4u);
    EXPECT_EQ(seen[i].index, i);
    total += seen[i].size;
  }
  EXPECT_EQ(seen.front().time, want["first_timestamp_ns"].get<std::int64_t>());
  EXPECT_EQ(seen.back().time, want["last_timestamp_ns"].get<std::int64_t>());
  EXPECT_EQ(total, want["total_blob_bytes"].get<std::uint64_t>());

  reader->select({});  // every topic again, from the start
  EXPECT_EQ(drain(*reader).size(), expected["message_count"].get<std::size_t>());
  EXPECT_THROW(reader->select({"/Dave/imu/data"}), BagError);
}

// The first message is the largest (a PointCloud2): later ones fit in its buffer.
TEST_F(Rosbag2Sqlite, S3eReusesTheMessageBuffer) {
  auto reader = open_rosbag2_sqlite(kS3eDb3);
  BagMessage message;
  ASSERT_TRUE(reader->next(message));
  ASSERT_EQ(message.data.size(), 31873u);
  const std::uint8_t* buffer = message.data.data();
  int reallocations = 0;
  while (reader->next(message)) reallocations += message.data.data() != buffer;
  EXPECT_EQ(reallocations, 0);
}

// The shared data is read-only on disk: reading must not create a journal or anything else.
TEST_F(Rosbag2Sqlite, ReadingCreatesNoFiles) {
  auto listing = [](const fs::path& dir) {
    std::set<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir)) names.insert(entry.path().filename());
    return names;
  };
  const auto before = listing(kS3eDir);
  {
    auto reader = open_rosbag2_sqlite(kS3eDb3);
    drain(*reader);
  }
  EXPECT_EQ(listing(kS3eDir), before);
}

// A bag whose last messages are still in its write-ahead log (the recorder's connection is open,
// rosbag2's "resilient" preset): they are read, so the file is not treated as immutable.
TEST_F(Rosbag2Sqlite, MessagesInTheWriteAheadLogAreRead) {
  const fs::path file = dir_ / "wal.db3";
  write_db3(file, humble_schema("INSERT INTO topics VALUES (1, '/a', 'std_msgs/msg/String', 'cdr', '');"),
            {{1, 1, 10, {1}}});
  sqlite3* recorder = nullptr;
  ASSERT_EQ(sqlite3_open(file.c_str(), &recorder), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(recorder,
                         "PRAGMA journal_mode=WAL; PRAGMA wal_autocheckpoint=0;"
                         "INSERT INTO messages VALUES (2, 1, 20, x'02');",
                         nullptr, nullptr, nullptr),
            SQLITE_OK);
  ASSERT_TRUE(fs::exists(file.string() + "-wal"));
  {
    auto reader = open_rosbag2_sqlite(file);
    EXPECT_EQ(reader->topics()[0].message_count, 2u);
    const std::vector<Seen> want = {{0, 10, 0, 1, 1}, {0, 20, 1, 1, 2}};
    EXPECT_EQ(drain(*reader), want);
  }
  sqlite3_close(recorder);
}

// Foxy: no schema or metadata table, no offered_qos_profiles. Ids out of time order, a tie, an
// empty body, topic ids not starting at 1.
TEST_F(Rosbag2Sqlite, FoxySchema) {
  const fs::path file = dir_ / "foxy.db3";
  const std::string schema = std::string(
      "CREATE TABLE topics(id INTEGER PRIMARY KEY,name TEXT NOT NULL,type TEXT NOT NULL,"
      "serialization_format TEXT NOT NULL);") + kMessagesTable + kTimestampIndex +
      "INSERT INTO topics VALUES (7, '/b', 'std_msgs/msg/String', 'cdr');"
      "INSERT INTO topics VALUES (3, '/a', 'sensor_msgs/msg/Imu', 'cdr');";
  write_db3(file, schema, {{1, 7, 300, {11, 0}}, {2, 3, 100, {12}}, {3, 3, 300, {13, 0, 0}},
                           {4, 7, 200, {}}, {5, 3, 50, {15}}});
  auto reader = open_rosbag2_sqlite(file);
  ASSERT_EQ(reader->topics().size(), 2u);
  EXPECT_EQ(reader->topics()[0].name, "/a");
  EXPECT_EQ(reader->topics()[0].type, "sensor_msgs/msg/Imu");
  EXPECT_EQ(reader->topics()[0].message_count, 3u);
  EXPECT_EQ(reader->topics()[1].name, "/b");
  EXPECT_EQ(reader->topics()[1].message_count, 2u);
  EXPECT_EQ(reader->start_time_ns(), 50);
  EXPECT_EQ(reader->end_time_ns(), 300);
  const std::vector<Seen> want = {
      {0, 50, 0, 1, 15}, {0, 100, 1, 1, 12}, {1, 200, 0, 0, -1}, {1, 300, 1, 2, 11}, {0, 300, 2, 3, 13}};
  EXPECT_EQ(drain(*reader), want);
  reader->select({"/b"});
  const std::vector<Seen> only_b = {{1, 200, 0, 0, -1}, {1, 300, 1, 2, 11}};
  EXPECT_EQ(drain(*reader), only_b);
}

// Without timestamp_idx (older bags) sqlite sorts; the order is the same.
TEST_F(Rosbag2Sqlite, WithoutTimestampIndex) {
  const fs::path file = dir_ / "no_index.db3";
  write_db3(file, std::string(kHumbleTables) + kMessagesTable +
                      "INSERT INTO topics VALUES (1, '/a', 'std_msgs/msg/String', 'cdr', '');",
            {{1, 1, 30, {1}}, {2, 1, 10, {2}}, {3, 1, 20, {3}}, {4, 1, 10, {4}}});
  auto reader = open_rosbag2_sqlite(file);
  const std::vector<Seen> want = {{0, 10, 0, 1, 2}, {0, 10, 1, 1, 4}, {0, 20, 2, 1, 3}, {0, 30, 3, 1, 1}};
  EXPECT_EQ(drain(*reader), want);
}

// Jazzy: schema version 4, message_definitions, type_description_hash.
TEST_F(Rosbag2Sqlite, JazzySchema) {
  const fs::path file = dir_ / "jazzy.db3";
  const std::string schema = std::string(
      "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY,ros_distro TEXT NOT NULL);"
      "INSERT INTO schema VALUES (4, 'jazzy');"
      "CREATE TABLE metadata(id INTEGER PRIMARY KEY,metadata_version INTEGER NOT NULL,metadata TEXT NOT NULL);"
      "CREATE TABLE topics(id INTEGER PRIMARY KEY,name TEXT NOT NULL,type TEXT NOT NULL,"
      "serialization_format TEXT NOT NULL,offered_qos_profiles TEXT NOT NULL,"
      "type_description_hash TEXT NOT NULL);"
      "CREATE TABLE message_definitions(id INTEGER PRIMARY KEY,topic_type TEXT NOT NULL,"
      "encoding TEXT NOT NULL,encoded_message_definition TEXT NOT NULL,type_description_hash TEXT NOT NULL);") +
      kMessagesTable + kTimestampIndex +
      "INSERT INTO topics VALUES (1, '/imu', 'sensor_msgs/msg/Imu', 'cdr', '- history: 3', 'RIHS01_ab');"
      "INSERT INTO topics VALUES (2, '/tf', 'tf2_msgs/msg/TFMessage', 'cdr', '', 'RIHS01_cd');"
      "INSERT INTO message_definitions VALUES (1, 'sensor_msgs/msg/Imu', 'ros2msg', 'std_msgs/Header header', "
      "'RIHS01_ab');";
  write_db3(file, schema, {{1, 2, 1000, {21}}, {2, 1, 1000, {22}}, {3, 1, 2000, {23}}});
  auto reader = open_rosbag2_sqlite(file);
  ASSERT_EQ(reader->topics().size(), 2u);
  EXPECT_EQ(reader->topics()[0].name, "/imu");
  EXPECT_EQ(reader->topics()[1].type, "tf2_msgs/msg/TFMessage");
  EXPECT_EQ(reader->topics()[0].message_count, 2u);
  EXPECT_EQ(reader->topics()[1].message_count, 1u);
  const std::vector<Seen> want = {{1, 1000, 0, 1, 21}, {0, 1000, 0, 1, 22}, {0, 2000, 1, 1, 23}};
  EXPECT_EQ(drain(*reader), want);
}

// The file is opened through a URI: characters a URI gives a meaning to must not change the path.
TEST_F(Rosbag2Sqlite, PathWithUriCharacters) {
  const fs::path file = dir_ / "a ?b#c%20d&mode=rw.db3";
  write_db3(file, humble_schema("INSERT INTO topics VALUES (1, '/a', 'std_msgs/msg/String', 'cdr', '');"),
            {{1, 1, 10, {1}}});
  auto reader = open_rosbag2_sqlite(file);
  EXPECT_EQ(drain(*reader).size(), 1u);
}

TEST_F(Rosbag2Sqlite, EmptyBag) {
  const fs::path file = dir_ / "empty.db3";
  write_db3(file, humble_schema("INSERT INTO topics VALUES (1, '/a', 'std_msgs/msg/String', 'cdr', '');"), {});
  auto reader = open_rosbag2_sqlite(file);
  EXPECT_EQ(reader->topics().size(), 1u);
  EXPECT_EQ(reader->start_time_ns(), 0);
  EXPECT_EQ(reader->end_time_ns(), 0);
  BagMessage message;
  EXPECT_FALSE(reader->next(message));
}

TEST_F(Rosbag2Sqlite, TruncatedFileIsABagError) {
  const fs::path file = dir_ / "truncated.db3";
  const auto half = fs::file_size(kS3eDb3) / 2;
  std::ifstream in(kS3eDb3, std::ios::binary);
  std::vector<char> bytes(half);
  in.read(bytes.data(), static_cast<std::streamsize>(half));
  std::ofstream(file, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(half));
  const std::string what = error_reading(file);
  EXPECT_NE(what.find("malformed"), std::string::npos) << what;
}

TEST_F(Rosbag2Sqlite, GarbageIsABagError) {
  const fs::path file = dir_ / "garbage.db3";
  std::vector<char> bytes(8192);
  std::uint32_t state = 12345;
  for (char& b : bytes) b = static_cast<char>((state = state * 1103515245u + 12345u) >> 24);
  std::ofstream(file, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  EXPECT_NE(error_reading(file).find("not a database"), std::string::npos);
}

TEST_F(Rosbag2Sqlite, EmptyFileAndMissingTablesAreBagErrors) {
  const fs::path empty = dir_ / "zero_bytes.db3";
  std::ofstream{empty};
  EXPECT_NE(error_reading(empty).find("no table 'topics'"), std::string::npos);
  const fs::path no_messages = dir_ / "no_messages.db3";
  write_db3(no_messages, "CREATE TABLE topics(id INTEGER PRIMARY KEY,name TEXT,type TEXT,serialization_format TEXT);", {});
  EXPECT_NE(error_reading(no_messages).find("no table 'messages'"), std::string::npos);
  const fs::path no_column = dir_ / "no_column.db3";
  write_db3(no_column, std::string("CREATE TABLE topics(id INTEGER PRIMARY KEY,name TEXT,type TEXT);") + kMessagesTable, {});
  EXPECT_NE(error_reading(no_column).find("no column 'serialization_format'"), std::string::npos);
  EXPECT_NE(error_reading(dir_ / "does_not_exist.db3").find("no such file"), std::string::npos);
}

TEST_F(Rosbag2Sqlite, UnknownSerializationFormatIsABagError) {
  const fs::path file = dir_ / "ros1_format.db3";
  write_db3(file, humble_schema("INSERT INTO topics VALUES (1, '/a', 'std_msgs/msg/String', 'cdr', '');"
                                "INSERT INTO topics VALUES (2, '/b', 'std_msgs/msg/String', 'ros1', '');"),
            {{1, 1, 5, {1}}});
  const std::string what = error_reading(file);
  EXPECT_NE(what.find("'ros1'"), std::string::npos) << what;
  EXPECT_NE(what.find("topic /b"), std::string::npos) << what;
}

// The messages before the bad row are delivered; the error names the row; reading can go on.
TEST_F(Rosbag2Sqlite, UnknownTopicIdIsABagErrorWhenReached) {
  const fs::path file = dir_ / "unknown_topic.db3";
  write_db3(file, humble_schema("INSERT INTO topics VALUES (1, '/a', 'std_msgs/msg/String', 'cdr', '');"),
            {{1, 1, 10, {1}}, {2, 99, 20, {2}}, {3, 1, 30, {3}}});
  auto reader = open_rosbag2_sqlite(file);
  EXPECT_EQ(reader->topics()[0].message_count, 2u);
  BagMessage message;
  ASSERT_TRUE(reader->next(message));
  EXPECT_EQ(message.receive_time_ns, 10);
  try {
    reader->next(message);
    ADD_FAILURE() << "no BagError for topic_id 99";
  } catch (const BagError& e) {
    EXPECT_NE(std::string(e.what()).find(file.string()), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("messages row 2 has topic_id 99"), std::string::npos) << e.what();
  }
  ASSERT_TRUE(reader->next(message));
  EXPECT_EQ(message.receive_time_ns, 30);
  EXPECT_EQ(message.index, 1u);
  EXPECT_FALSE(reader->next(message));
}

TEST_F(Rosbag2Sqlite, NegativeTimestampIsABagErrorNamingTheMessage) {
  const fs::path file = dir_ / "negative.db3";
  write_db3(file, humble_schema("INSERT INTO topics VALUES (1, '/a', 'std_msgs/msg/String', 'cdr', '');"
                                "INSERT INTO topics VALUES (2, '/b', 'std_msgs/msg/String', 'cdr', '');"),
            {{1, 2, -5, {1}}, {2, 2, -5, {2}}, {3, 1, 30, {3}}});
  try {
    open_rosbag2_sqlite(file);
    ADD_FAILURE() << "no BagError for a negative timestamp";
  } catch (const BagError& e) {
    EXPECT_EQ(e.file(), file.string());
    EXPECT_EQ(e.topic(), "/b");
    EXPECT_EQ(e.index(), std::optional<std::uint64_t>(0));
    EXPECT_NE(std::string(e.what()).find("negative receive timestamp -5"), std::string::npos) << e.what();
  }
}

TEST_F(Rosbag2Sqlite, NonIntegerTimestampIsABagErrorNamingTopicAndIndex) {
  const fs::path file = dir_ / "real_timestamp.db3";
  write_db3(file, humble_schema("INSERT INTO topics VALUES (1, '/a', 'std_msgs/msg/String', 'cdr', '');"
                                "INSERT INTO messages VALUES (1, 1, 10, x'01');"
                                "INSERT INTO messages VALUES (2, 1, 15.5, x'02');"
                                "INSERT INTO messages VALUES (3, 1, 30, x'03');"),
            {});
  auto reader = open_rosbag2_sqlite(file);
  BagMessage message;
  ASSERT_TRUE(reader->next(message));
  try {
    reader->next(message);
    ADD_FAILURE() << "no BagError for timestamp 15.5";
  } catch (const BagError& e) {
    EXPECT_EQ(e.topic(), "/a");
    EXPECT_EQ(e.index(), std::optional<std::uint64_t>(1));
    EXPECT_NE(std::string(e.what()).find("bad receive timestamp '15.5'"), std::string::npos) << e.what();
  }
  ASSERT_TRUE(reader->next(message));
  EXPECT_EQ(message.receive_time_ns, 30);
  EXPECT_EQ(message.index, 2u);
}

TEST_F(Rosbag2Sqlite, NullBodyIsABagErrorNamingTopicAndIndex) {
  const fs::path file = dir_ / "null_body.db3";
  write_db3(file, std::string(kHumbleTables) +
                      "CREATE TABLE messages(id INTEGER PRIMARY KEY,topic_id INTEGER,timestamp INTEGER,data BLOB);"
                      "INSERT INTO topics VALUES (1, '/a', 'std_msgs/msg/String', 'cdr', '');",
            {{1, 1, 10, {1}}});
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(file.c_str(), &db), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(db, "INSERT INTO messages VALUES (2, 1, 20, NULL)", nullptr, nullptr, nullptr), SQLITE_OK);
    sqlite3_close(db);
  }
  auto reader = open_rosbag2_sqlite(file);
  BagMessage message;
  ASSERT_TRUE(reader->next(message));
  try {
    reader->next(message);
    ADD_FAILURE() << "no BagError for a NULL body";
  } catch (const BagError& e) {
    EXPECT_EQ(e.topic(), "/a");
    EXPECT_EQ(e.index(), std::optional<std::uint64_t>(1));
  }
}

}  // namespace
}  // namespace colrio::bag
