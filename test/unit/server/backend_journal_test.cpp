// backend_journal.bin: records round-trip, a journal cut short replays up to its last complete
// record, and corruption (a flipped byte, a bad magic or version, an impossible length) is an
// error naming the file, the record and its offset, before anything is allocated from it.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <new>
#include <string>
#include <vector>

#include <colrio/codec/cloud_codec.hpp>
#include <colrio/msgs/convert.hpp>

#include "backend_journal.hpp"
#include "replay.hpp"

// The largest single allocation while armed: the huge-length test checks the reader refuses the
// length before it allocates anything near it.
namespace {
std::atomic<bool> g_track{false};
std::atomic<std::size_t> g_largest{0};
}  // namespace

// GCC takes malloc/free in replacement operators for a mismatch once it inlines them into
// allocators (-Wmismatched-new-delete); here new and delete are both replaced, so they match.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t size) {
  if (g_track) {
    std::size_t seen = g_largest;
    while (size > seen && !g_largest.compare_exchange_weak(seen, size)) {
    }
  }
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
#pragma GCC diagnostic pop

using namespace colrio;
namespace fs = std::filesystem;
using server::JournalError;
using server::JournalReader;
using server::JournalRecord;
using server::JournalWriter;
using server::RecordType;

namespace {

msgs::Keyframe keyframe(std::uint16_t robot, std::uint32_t index) {
  msgs::Keyframe kf;
  kf.schema_version(msgs::KEYFRAME_SCHEMA_VERSION);
  kf.robot_id(robot);
  kf.session_id(7);
  kf.index(index);
  kf.stamp(100.0 + index);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = Eigen::Vector3d(1.0 * index, 0.5 * robot, 0.0);
  kf.odom_T_body(msgs::to_msg(pose));
  kf.prev_T_body(msgs::to_msg(Eigen::Isometry3d::Identity()));
  kf.relative_covariance(msgs::to_msg((Eigen::Matrix<double, 6, 6>::Identity() * 1e-4).eval()));
  kf.gravity_body({0.0, 0.0, -1.0});
  kf.cloud_follows(true);
  return kf;
}

msgs::KeyframeCloud cloud(std::uint16_t robot, std::uint32_t index) {
  geometry::PointCloud points;
  for (int i = 0; i < 300; ++i) {
    points.xyz.emplace_back(0.1f * i, std::sin(0.1f * i) + robot, 1.0f + 0.01f * index);
    points.intensity.push_back(static_cast<float>(i % 100));
  }
  msgs::KeyframeCloud kc;
  kc.schema_version(msgs::KEYFRAME_CLOUD_SCHEMA_VERSION);
  kc.robot_id(robot);
  kc.session_id(7);
  kc.index(index);
  codec::EncodeOptions options;
  kc.cloud(codec::encode_cloud(points, options));
  kc.cloud_codec(static_cast<std::uint8_t>(options.codec));
  kc.cloud_step_m(options.step_m);
  kc.cloud_point_count(static_cast<std::uint32_t>(points.size()));
  return kc;
}

msgs::RangeBatch batch(std::uint16_t robot, std::uint16_t peer, std::uint32_t index) {
  msgs::RangeBatch b;
  b.schema_version(msgs::RANGE_BATCH_SCHEMA_VERSION);
  b.robot_id(robot);
  b.session_id(7);
  b.batch_index(index);
  for (int i = 0; i < 3; ++i) {
    msgs::Range r;
    r.stamp(100.0 + index + 0.1 * i);
    r.from_node(robot);
    r.to_node(peer);
    r.distance_m(5.0f + 0.25f * i);
    r.signal_reported(i != 2);
    r.fp_rssi_db(-83.0f - i);
    r.rx_rssi_db(-80.0f);
    r.keyframe_index(index);
    r.keyframe_T_body(msgs::to_msg(Eigen::Isometry3d::Identity()));
    b.ranges().push_back(r);
  }
  return b;
}

server::MapperSettings settings() {
  server::MapperSettings s;
  s.loops = false;  // keeps the replay test fast; the journal does not care
  s.calibrate_noise = true;  // not the default, so the round trip shows it
  s.uwb_max_rssi_gap_db = 8.5;
  s.antennas[0] = Eigen::Vector3d(0.1, -0.2, 0.3);
  s.antennas[1] = Eigen::Vector3d(1.0 / 3.0, 0.0, 0.7);
  s.sensor_origin = Eigen::Vector3d(0.0, 0.0, 0.123456789012345);
  s.update_keyframes_per_robot = 2;
  s.limits.max_robots = 8;
  return s;
}

std::string fresh_dir(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / ("backend_journal_test_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

/// Two robots' keyframes (pose part, then cloud) and ranges with update markers, as a server
/// journals them: 7 records per round, 4 rounds; ends with the finish marker when `finish`.
std::string write_mission(const std::string& dir, bool finish = true) {
  JournalWriter w(dir, settings());
  for (std::uint32_t i = 0; i < 4; ++i) {
    w.keyframe(keyframe(0, i));
    w.cloud(cloud(0, i));
    w.ranges(batch(0, 1, i));
    w.keyframe(keyframe(1, i));
    w.cloud(cloud(1, i));
    w.ranges(batch(1, 0, i));
    w.update_marker();
  }
  if (finish) w.finish_marker();
  return w.path();
}

std::vector<JournalRecord> read_all(const std::string& path, std::string* truncation = nullptr) {
  JournalReader reader(path);
  std::vector<JournalRecord> records;
  JournalRecord r;
  while (reader.next(r)) records.push_back(r);
  if (truncation) *truncation = reader.truncation();
  return records;
}

std::vector<char> bytes_of(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const std::string& path, const std::vector<char>& bytes) {
  std::ofstream(path, std::ios::binary | std::ios::trunc).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::string error_of(const std::string& path) {
  try {
    read_all(path);
  } catch (const JournalError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(BackendJournal, RecordsAndSettingsRoundTrip) {
  const std::string dir = fresh_dir("round_trip");
  const msgs::Keyframe kf = keyframe(1, 3);
  const msgs::KeyframeCloud kc = cloud(1, 3);
  const msgs::RangeBatch rb = batch(1, 0, 9);
  {
    JournalWriter w(dir, settings());
    w.keyframe(kf);
    w.cloud(kc);
    w.ranges(rb);
    w.update_marker();
    w.finish_marker();
  }
  JournalReader reader(dir + "/backend_journal.bin");
  EXPECT_EQ(server::to_json(reader.settings()), server::to_json(settings()));  // doubles exactly
  EXPECT_EQ(reader.settings().antennas.at(1).x(), 1.0 / 3.0);
  JournalRecord r;
  ASSERT_TRUE(reader.next(r));
  EXPECT_EQ(r.type, RecordType::kKeyframe);
  EXPECT_EQ(r.number, 1u);
  EXPECT_TRUE(reader.keyframe(r) == kf);
  ASSERT_TRUE(reader.next(r));
  EXPECT_EQ(r.type, RecordType::kKeyframeCloud);
  EXPECT_TRUE(reader.cloud(r) == kc);
  ASSERT_TRUE(reader.next(r));
  EXPECT_EQ(r.type, RecordType::kRangeBatch);
  EXPECT_TRUE(reader.range_batch(r) == rb);
  ASSERT_TRUE(reader.next(r));
  EXPECT_EQ(r.type, RecordType::kUpdate);
  EXPECT_TRUE(r.payload.empty());
  ASSERT_TRUE(reader.next(r));
  EXPECT_EQ(r.type, RecordType::kFinish);
  EXPECT_FALSE(reader.next(r));
  EXPECT_TRUE(reader.finished());
  EXPECT_TRUE(reader.truncation().empty());
  EXPECT_EQ(reader.offset(), reader.size());
}

TEST(BackendJournal, ARestartedServerMovesTheOldJournalAside) {
  const std::string dir = fresh_dir("aside");
  write_mission(dir);
  const auto first = bytes_of(dir + "/backend_journal.bin");
  { JournalWriter w(dir, settings()); }
  { JournalWriter w(dir, settings()); }
  EXPECT_EQ(bytes_of(dir + "/backend_journal.1.bin"), first);
  EXPECT_TRUE(fs::exists(dir + "/backend_journal.2.bin"));
  EXPECT_EQ(read_all(dir + "/backend_journal.1.bin").size(), 29u);
  EXPECT_TRUE(read_all(dir + "/backend_journal.bin").empty());
}

TEST(BackendJournal, ACutShortTailGivesEveryCompleteRecordAndAWarning) {
  const std::string dir = fresh_dir("truncated");
  const std::string path = write_mission(dir, false);
  const auto intact = read_all(path);
  ASSERT_EQ(intact.size(), 28u);
  const auto bytes = bytes_of(path);
  // Cut inside the last cloud (record 26), inside a record's head, and right after a record.
  const std::size_t cloud_offset = intact[25].offset;
  for (const std::size_t cut : {cloud_offset + 100, cloud_offset + 3, static_cast<std::size_t>(intact[26].offset)}) {
    write_bytes(path, std::vector<char>(bytes.begin(), bytes.begin() + static_cast<long>(cut)));
    std::string truncation;
    const auto records = read_all(path, &truncation);
    const std::size_t complete = cut == intact[26].offset ? 26 : 25;
    ASSERT_EQ(records.size(), complete) << "cut at " << cut;
    for (std::size_t i = 0; i < complete; ++i) {
      EXPECT_EQ(records[i].payload, intact[i].payload);
      EXPECT_EQ(records[i].type, intact[i].type);
    }
    if (complete == 25) {
      EXPECT_NE(truncation.find("record 26 "), std::string::npos) << truncation;
      EXPECT_NE(truncation.find("offset " + std::to_string(cloud_offset)), std::string::npos) << truncation;
    } else {
      EXPECT_TRUE(truncation.empty()) << truncation;
    }
  }
}

TEST(BackendJournal, AFlippedByteIsAnErrorNamingTheRecordAndItsOffset) {
  const std::string dir = fresh_dir("flipped");
  const std::string path = write_mission(dir);
  const auto intact = read_all(path);
  auto bytes = bytes_of(path);
  const std::size_t offset = intact[4].offset;  // record 5: robot 1's first cloud
  bytes[offset + 5 + 200] ^= 0x10;
  write_bytes(path, bytes);
  const std::string error = error_of(path);
  EXPECT_NE(error.find(path), std::string::npos) << error;
  EXPECT_NE(error.find("record 5 at offset " + std::to_string(offset)), std::string::npos) << error;
  EXPECT_NE(error.find("CRC mismatch"), std::string::npos) << error;

  bytes = bytes_of(write_mission(fresh_dir("flipped_type")));
  bytes[intact[2].offset] = 9;  // record 3's type
  write_bytes(path, bytes);
  EXPECT_NE(error_of(path).find("record 3 at offset " + std::to_string(intact[2].offset) + ": unknown record type 9"),
            std::string::npos) << error_of(path);
}

TEST(BackendJournal, BadHeadersAreErrors) {
  const std::string path = write_mission(fresh_dir("header"));
  const auto intact = bytes_of(path);
  auto bytes = intact;
  bytes[0] = 'X';
  write_bytes(path, bytes);
  EXPECT_NE(error_of(path).find("bad magic"), std::string::npos) << error_of(path);
  bytes = intact;
  bytes[8] = 1;  // format version 1: keyframes in one part
  write_bytes(path, bytes);
  EXPECT_NE(error_of(path).find("unknown format version 1"), std::string::npos) << error_of(path);
  bytes = intact;
  bytes[20] ^= 0x01;  // inside the settings
  write_bytes(path, bytes);
  EXPECT_NE(error_of(path).find("header: CRC mismatch"), std::string::npos) << error_of(path);
  write_bytes(path, std::vector<char>(intact.begin(), intact.begin() + 10));
  EXPECT_NE(error_of(path).find("fewer than a header"), std::string::npos) << error_of(path);
  fs::remove(path);
  EXPECT_NE(error_of(path).find("cannot be read"), std::string::npos) << error_of(path);
}

TEST(BackendJournal, AHugeLengthIsAnErrorBeforeAnyAllocation) {
  const std::string path = write_mission(fresh_dir("huge"));
  const auto intact = read_all(path);
  auto bytes = bytes_of(path);
  const std::size_t offset = intact[1].offset;  // record 2: a cloud
  for (int i = 0; i < 4; ++i) bytes[offset + 1 + i] = static_cast<char>(0xF0);
  write_bytes(path, bytes);
  g_largest = 0;
  g_track = true;
  const std::string error = error_of(path);
  g_track = false;
  EXPECT_NE(error.find("record 2 at offset " + std::to_string(offset) + ": impossible length 4042322160"),
            std::string::npos) << error;
  EXPECT_GT(g_largest.load(), 0u);  // the tracking saw the reader's own allocations
  EXPECT_LT(g_largest.load(), std::size_t{1} << 20) << "the reader allocated from the length it refused";
}

TEST(BackendJournal, ReplayWritesTheMapperOutputsAndTheSameTwice) {
  const std::string dir = fresh_dir("replay");
  write_mission(dir);
  server::replay_journal(dir, dir + "/a");
  server::replay_journal(dir, dir + "/b");
  for (const char* file : {"graph.g2o", "ranges.csv", "robot_0.tum", "robot_1.tum"}) {
    const auto a = bytes_of(dir + "/a/" + file);
    EXPECT_FALSE(a.empty()) << file;
    EXPECT_EQ(a, bytes_of(dir + "/b/" + file)) << file;
  }
  std::ifstream summary(dir + "/a/summary.json");
  const auto json = nlohmann::json::parse(summary);
  EXPECT_EQ(json["keyframes"], 8);
  EXPECT_EQ(json["clouds"], 8);
  EXPECT_EQ(json["range_batches"], 8);
  EXPECT_EQ(json["backend"]["updates"], 4);
  EXPECT_EQ(json["robots"]["1"]["keyframes"], 4);
  EXPECT_EQ(json["robots"]["1"]["ranges"], 12);
  EXPECT_TRUE(json["replay"]["complete"].get<bool>());
  EXPECT_FALSE(json.contains("traffic"));
  EXPECT_THROW(server::replay_journal(dir, dir), std::runtime_error);  // would overwrite the live outputs
}

TEST(BackendJournal, ReplayOfACutShortJournalEndsAtItsLastCompleteRecord) {
  const std::string dir = fresh_dir("replay_cut");
  const std::string path = write_mission(dir, false);
  const auto intact = read_all(path);
  const auto bytes = bytes_of(path);
  write_bytes(path, std::vector<char>(bytes.begin(), bytes.begin() + static_cast<long>(intact[24].offset + 50)));
  server::replay_journal(dir, dir + "/out");
  std::ifstream summary(dir + "/out/summary.json");
  const auto json = nlohmann::json::parse(summary);
  EXPECT_EQ(json["keyframes"], 7);  // record 25, robot 1's fourth keyframe, is cut short
  EXPECT_EQ(json["clouds"], 7);
  EXPECT_EQ(json["replay"]["records"], 24);
  EXPECT_FALSE(json["replay"]["complete"].get<bool>());
  EXPECT_NE(json["replay"]["truncation"].get<std::string>().find("record 25"), std::string::npos);
}
