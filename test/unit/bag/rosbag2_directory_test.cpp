// rosbag2 directories: metadata.yaml over the shared reference bags, split bags of two .db3 built
// here with the sqlite3 C API (merged in time), and broken metadata.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <tuple>
#include <vector>

#include "../../temp_dir.hpp"
#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/bag_reader.hpp"
#include "colrio/bag/rosbag2_directory.hpp"
#include "colrio/bag/rosbag2_sqlite.hpp"

namespace colrio::bag {
namespace {

namespace fs = std::filesystem;

const fs::path kRosbag2 = fs::path(COLRIO_SHARED_DATA) / "rosbag2";

// (topic, time, index, size, first byte): what a reader yields, the first byte standing for the body.
using Seen = std::tuple<std::size_t, std::int64_t, std::uint64_t, std::size_t, int>;

std::vector<Seen> drain(BagReader& reader) {
  std::vector<Seen> seen;
  BagMessage message;
  while (reader.next(message)) {
    seen.emplace_back(message.topic, message.receive_time_ns, message.index, message.data.size(),
                      message.data.empty() ? -1 : message.data[0]);
  }
  return seen;
}

struct Row {
  std::int64_t topic_id, timestamp;
  std::uint8_t first_byte;
};

// A Humble-schema .db3 with these topics (id 1, 2, ...: name, type) and rows.
void write_db3(const fs::path& file, const std::vector<std::pair<std::string, std::string>>& topics,
               const std::vector<Row>& rows) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(file.c_str(), &db), SQLITE_OK);
  std::string sql =
      "PRAGMA synchronous=OFF; PRAGMA journal_mode=MEMORY;"  // as rosbag2 writes; fast fixtures
      "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY,ros_distro TEXT NOT NULL);"
      "INSERT INTO schema VALUES (3, 'humble');"
      "CREATE TABLE topics(id INTEGER PRIMARY KEY,name TEXT NOT NULL,type TEXT NOT NULL,"
      "serialization_format TEXT NOT NULL,offered_qos_profiles TEXT NOT NULL);"
      "CREATE TABLE messages(id INTEGER PRIMARY KEY,topic_id INTEGER NOT NULL,timestamp INTEGER NOT NULL, "
      "data BLOB NOT NULL);"
      "CREATE INDEX timestamp_idx ON messages (timestamp ASC);";
  for (std::size_t i = 0; i < topics.size(); ++i) {
    sql += "INSERT INTO topics VALUES (" + std::to_string(i + 1) + ", '" + topics[i].first + "', '" +
           topics[i].second + "', 'cdr', '');";
  }
  for (const Row& row : rows) {  // a two-byte body: first_byte, 0
    char body[8];
    std::snprintf(body, sizeof body, "x'%02x00'", row.first_byte);
    sql += "INSERT INTO messages (topic_id, timestamp, data) VALUES (" + std::to_string(row.topic_id) + ", " +
           std::to_string(row.timestamp) + ", " + body + ");";
  }
  char* error = nullptr;
  ASSERT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &error), SQLITE_OK) << error;
  ASSERT_EQ(sqlite3_close(db), SQLITE_OK);
}

class Rosbag2Directory : public ::testing::Test {
 protected:

  void write_metadata(const std::string& text) const { std::ofstream(dir_ / "metadata.yaml") << text; }

  static std::string metadata(int version, const std::string& storage, const std::vector<std::string>& files) {
    std::string text = "rosbag2_bagfile_information:\n  version: " + std::to_string(version) +
                       "\n  storage_identifier: " + storage + "\n  relative_file_paths:\n";
    for (const auto& f : files) text += "    - " + f + "\n";
    return text;
  }

  // Opening dir_ (and reading it to the end) throws a BagError whose text holds `needle`.
  std::string error_opening(const std::string& needle) const {
    try {
      auto reader = open_rosbag2_directory(dir_);
      drain(*reader);
    } catch (const BagError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      return e.what();
    }
    ADD_FAILURE() << dir_ << " opened without a BagError";
    return {};
  }

  // File 0: /a and /b; file 1: /b (continuing) and /c. Their times overlap, with ties.
  void write_split_bag() const {
    write_db3(dir_ / "split_0.db3", {{"/a", "std_msgs/msg/String"}, {"/b", "sensor_msgs/msg/Imu"}},
              {{1, 100, 1}, {2, 150, 2}, {1, 200, 3}, {2, 300, 4}});
    write_db3(dir_ / "split_1.db3", {{"/c", "std_msgs/msg/Float64MultiArray"}, {"/b", "sensor_msgs/msg/Imu"}},
              {{2, 300, 5}, {1, 250, 6}, {2, 400, 7}, {1, 400, 8}});
    write_metadata(metadata(5, "sqlite3", {"split_0.db3", "split_1.db3"}));
  }

  const test::TempDir tmp_{"colrio_rosbag2_directory"};
  const fs::path dir_ = tmp_.path();
};

// The directory and its .db3 read alone give the same topics and the same stream.
TEST_F(Rosbag2Directory, S3eSameAsItsDb3) {
  const fs::path dir = kRosbag2 / "s3e_layout";
  auto bag = open_rosbag2_directory(dir);
  auto db3 = open_rosbag2_sqlite(dir / "s3e_layout_0.db3");
  EXPECT_EQ(bag->path(), dir);
  ASSERT_EQ(bag->topics().size(), 9u);
  for (std::size_t i = 0; i < 9; ++i) {
    EXPECT_EQ(bag->topics()[i].name, db3->topics()[i].name);
    EXPECT_EQ(bag->topics()[i].type, db3->topics()[i].type);
    EXPECT_EQ(bag->topics()[i].message_count, db3->topics()[i].message_count);
  }
  EXPECT_EQ(bag->topics()[5].name, "/Bob/nlink_linktrack_nodeframe2");
  EXPECT_EQ(bag->topics()[5].message_count, 50u);
  EXPECT_EQ(bag->start_time_ns(), 1700000000001000000);
  EXPECT_EQ(bag->end_time_ns(), 1700000000991000000);
  const auto seen = drain(*bag);
  EXPECT_EQ(seen.size(), 480u);
  EXPECT_EQ(seen, drain(*db3));
  bag->select({"/Carol/velodyne_points"});
  const auto clouds = drain(*bag);
  ASSERT_EQ(clouds.size(), 10u);
  for (std::size_t i = 0; i < clouds.size(); ++i) {
    EXPECT_EQ(std::get<0>(clouds[i]), 6u);
    EXPECT_EQ(std::get<2>(clouds[i]), i);
    EXPECT_EQ(std::get<3>(clouds[i]), 31873u);
  }
}

// The VLP-16 bag: 4 VelodyneScan messages from the start to the end metadata.yaml states.
TEST_F(Rosbag2Directory, Vlp16ScanBag) {
  const fs::path dir = kRosbag2 / "vlp16_scan_bag";
  const YAML::Node info = YAML::LoadFile((dir / "metadata.yaml").string())["rosbag2_bagfile_information"];
  const auto start = info["starting_time"]["nanoseconds_since_epoch"].as<std::int64_t>();
  const auto duration = info["duration"]["nanoseconds"].as<std::int64_t>();
  auto bag = open_bag(dir);
  ASSERT_EQ(bag->topics().size(), 1u);
  EXPECT_EQ(bag->topics()[0].name, "/velodyne_packets");
  EXPECT_EQ(bag->topics()[0].type, "velodyne_msgs/msg/VelodyneScan");
  EXPECT_EQ(bag->topics()[0].message_count, info["message_count"].as<std::uint64_t>());
  EXPECT_EQ(bag->start_time_ns(), start);
  EXPECT_EQ(bag->end_time_ns(), start + duration);
  const auto seen = drain(*bag);
  ASSERT_EQ(seen.size(), 4u);
  EXPECT_EQ(std::get<1>(seen.front()), start);
  EXPECT_EQ(std::get<1>(seen.back()), start + duration);
  // Body sizes as Debian's sqlite3 CLI reports them (length(data)); every body starts with the
  // CDR_LE encapsulation header 00 01 00 00.
  const std::size_t sizes[] = {183648, 183648, 183648, 182432};
  for (std::size_t i = 0; i < seen.size(); ++i) {
    EXPECT_EQ(std::get<0>(seen[i]), 0u);
    EXPECT_EQ(std::get<2>(seen[i]), i);
    EXPECT_EQ(std::get<3>(seen[i]), sizes[i]);
    EXPECT_EQ(std::get<4>(seen[i]), 0);
    if (i > 0) {
      EXPECT_GT(std::get<1>(seen[i]), std::get<1>(seen[i - 1]));
    }
  }
}

TEST_F(Rosbag2Directory, SplitBagMergedInTimeWithTiesInFileOrder) {
  write_split_bag();
  auto bag = open_rosbag2_directory(dir_);
  ASSERT_EQ(bag->topics().size(), 3u);  // first-seen order: /a, /b from file 0, then /c
  EXPECT_EQ(bag->topics()[0].name, "/a");
  EXPECT_EQ(bag->topics()[1].name, "/b");
  EXPECT_EQ(bag->topics()[2].name, "/c");
  EXPECT_EQ(bag->topics()[2].type, "std_msgs/msg/Float64MultiArray");
  EXPECT_EQ(bag->topics()[0].message_count, 2u);
  EXPECT_EQ(bag->topics()[1].message_count, 4u);
  EXPECT_EQ(bag->topics()[2].message_count, 2u);
  EXPECT_EQ(bag->start_time_ns(), 100);
  EXPECT_EQ(bag->end_time_ns(), 400);
  // At 300 file 0's /b comes before file 1's /b; at 400 file 1's own order (by id): /b, then /c.
  const std::vector<Seen> want = {{0, 100, 0, 2, 1}, {1, 150, 0, 2, 2}, {0, 200, 1, 2, 3}, {2, 250, 0, 2, 6},
                                  {1, 300, 1, 2, 4}, {1, 300, 2, 2, 5}, {1, 400, 3, 2, 7}, {2, 400, 1, 2, 8}};
  EXPECT_EQ(drain(*bag), want);

  bag->select({"/b"});  // over both files, numbered 0..3 throughout
  const std::vector<Seen> only_b = {{1, 150, 0, 2, 2}, {1, 300, 1, 2, 4}, {1, 300, 2, 2, 5}, {1, 400, 3, 2, 7}};
  EXPECT_EQ(drain(*bag), only_b);
  bag->select({"/c", "/a"});
  const std::vector<Seen> a_and_c = {{0, 100, 0, 2, 1}, {0, 200, 1, 2, 3}, {2, 250, 0, 2, 6}, {2, 400, 1, 2, 8}};
  EXPECT_EQ(drain(*bag), a_and_c);
  EXPECT_THROW(bag->select({"/d"}), BagError);
}

// Jazzy's metadata (version 9) may list the files only under files[].path. An empty file adds
// its topic but not its (0, 0) time range.
TEST_F(Rosbag2Directory, FilesListedUnderFilesPath) {
  write_db3(dir_ / "only_0.db3", {{"/a", "std_msgs/msg/String"}}, {{1, 10, 1}, {1, 20, 2}});
  write_db3(dir_ / "only_1.db3", {{"/z", "std_msgs/msg/Empty"}}, {});
  write_db3(dir_ / "only_2.db3", {{"/a", "std_msgs/msg/String"}}, {{1, 30, 3}});
  write_metadata(
      "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: sqlite3\n  files:\n"
      "    - path: only_0.db3\n      message_count: 2\n    - path: only_1.db3\n      message_count: 0\n"
      "    - path: only_2.db3\n      message_count: 1\n");
  auto bag = open_rosbag2_directory(dir_);
  const std::vector<Seen> want = {{0, 10, 0, 2, 1}, {0, 20, 1, 2, 2}, {0, 30, 2, 2, 3}};
  EXPECT_EQ(drain(*bag), want);
  ASSERT_EQ(bag->topics().size(), 2u);
  EXPECT_EQ(bag->topics()[0].message_count, 3u);
  EXPECT_EQ(bag->topics()[1].name, "/z");
  EXPECT_EQ(bag->topics()[1].message_count, 0u);
  EXPECT_EQ(bag->start_time_ns(), 10);
  EXPECT_EQ(bag->end_time_ns(), 30);
}

// storage_identifier mcap goes to the MCAP reader (the listed path is absolute).
TEST_F(Rosbag2Directory, McapStorage) {
  const fs::path mcap = kRosbag2 / "s3e_layout" / "s3e_layout.mcap";
  write_metadata(metadata(8, "mcap", {mcap.string()}));
  auto bag = open_rosbag2_directory(dir_);
  auto db3 = open_rosbag2_sqlite(kRosbag2 / "s3e_layout" / "s3e_layout_0.db3");
  ASSERT_EQ(bag->topics().size(), db3->topics().size());
  for (std::size_t i = 0; i < db3->topics().size(); ++i) EXPECT_EQ(bag->topics()[i].name, db3->topics()[i].name);
  EXPECT_EQ(drain(*bag), drain(*db3));
}

TEST_F(Rosbag2Directory, MissingListedFileIsABagErrorNamingIt) {
  write_db3(dir_ / "here_0.db3", {{"/a", "std_msgs/msg/String"}}, {{1, 10, 1}});
  write_metadata(metadata(5, "sqlite3", {"here_0.db3", "gone_1.db3"}));
  try {
    open_rosbag2_directory(dir_);
    ADD_FAILURE() << "no BagError";
  } catch (const BagError& e) {
    EXPECT_EQ(e.file(), (dir_ / "gone_1.db3").string());
    EXPECT_NE(std::string(e.what()).find("missing"), std::string::npos) << e.what();
  }
}

TEST_F(Rosbag2Directory, ConflictingTopicTypeIsABagError) {
  write_db3(dir_ / "t_0.db3", {{"/a", "std_msgs/msg/String"}}, {{1, 10, 1}});
  write_db3(dir_ / "t_1.db3", {{"/a", "sensor_msgs/msg/Imu"}}, {{1, 20, 2}});
  write_metadata(metadata(5, "sqlite3", {"t_0.db3", "t_1.db3"}));
  const std::string what = error_opening("topic /a");
  EXPECT_NE(what.find("t_1.db3"), std::string::npos) << what;
  EXPECT_NE(what.find("sensor_msgs/msg/Imu"), std::string::npos) << what;
}

// A broken file of the split bag is reported under its own name.
TEST_F(Rosbag2Directory, BadDb3InTheSplitBagIsABagErrorNamingIt) {
  write_db3(dir_ / "ok_0.db3", {{"/a", "std_msgs/msg/String"}}, {{1, 10, 1}});
  std::ofstream(dir_ / "bad_1.db3") << std::string(4096, 'x');
  write_metadata(metadata(5, "sqlite3", {"ok_0.db3", "bad_1.db3"}));
  error_opening((dir_ / "bad_1.db3").string());
}

TEST_F(Rosbag2Directory, BadMetadataIsABagErrorNamingIt) {
  const std::string file = (dir_ / "metadata.yaml").string();
  const auto error_naming_metadata = [&](const std::string& needle) {
    EXPECT_NE(error_opening(needle).find(file + ": "), std::string::npos);
  };
  write_db3(dir_ / "m_0.db3", {{"/a", "std_msgs/msg/String"}}, {{1, 10, 1}});
  error_naming_metadata("cannot read");  // no metadata.yaml at all
  write_metadata(metadata(3, "sqlite3", {"m_0.db3"}));
  error_naming_metadata("line 2: metadata version 3 is not supported");
  write_metadata(metadata(10, "sqlite3", {"m_0.db3"}));
  error_naming_metadata("metadata version 10 is not supported");
  write_metadata(metadata(5, "leveldb", {"m_0.db3"}));
  error_naming_metadata("storage 'leveldb' is not supported");
  write_metadata(metadata(5, "sqlite3", {}));
  error_naming_metadata("lists no files");
  write_metadata("rosbag2_bagfile_information:\n  version: [5\n");
  error_naming_metadata("not valid YAML");
  write_metadata("some_other_tool:\n  version: 5\n");
  error_naming_metadata("rosbag2_bagfile_information");
  write_metadata("rosbag2_bagfile_information:\n  version: five\n  storage_identifier: sqlite3\n");
  error_naming_metadata("version: not a valid value");
  write_metadata("rosbag2_bagfile_information:\n  version: 5\n  relative_file_paths: [m_0.db3]\n");
  error_naming_metadata("no key storage_identifier");
  write_metadata(metadata(5, "sqlite3", {"m_0.db3"}) + "  compression_format: zstd\n  compression_mode: FILE\n");
  error_naming_metadata("compression_format zstd");
}

}  // namespace
}  // namespace colrio::bag
