// central_server --replay: a short real mission (server and three robot_node processes over DDS on
// a simulated ugv3_campus slice) journals the back end's input; two replays of that journal,
// without DDS, write the same graph, ranges and trajectories as each other and as the live server,
// which fed the same input in the same order; the map, written by core/io or through pcl::io, holds
// the same points; the live server's MCAP recording (--record) and the replay's are the same file.
// Bad journals and flag combinations end clearly.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <colrio/bag/bag_reader.hpp>
#include <colrio/bag/mcap.hpp>
#include <colrio/bag/messages.hpp>
#include <colrio/bag/viz_messages.hpp>
#include <colrio/io/pcd.hpp>
#include <colrio/io/trajectory.hpp>

#include "mission.hpp"
#include "process.hpp"

using namespace std::chrono_literals;
using colrio::test::Process;
using colrio::test::read_file;
using colrio::test::wait_until;

namespace {

constexpr int kRobots = 3;
constexpr double kSeconds = 45.0;  // 1 s at rest, then about 60 m of driving per robot

/// Runs central_server with `args` to its end; its exit code, or -1 when it did not end in time.
int run_server(const std::vector<std::string>& args, const std::string& log) {
  std::vector<std::string> argv{CENTRAL_SERVER};
  argv.insert(argv.end(), args.begin(), args.end());
  Process p(argv, log);
  int code = -1;
  return p.wait(120s, &code) ? code : -1;
}

std::vector<char> bytes_of(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

nlohmann::json summary_of(const std::string& dir) { return nlohmann::json::parse(read_file(dir + "/summary.json")); }

// --record: the live server's MCAP recording of the swarm view and a replay's are the same bytes,
// and it reads back as what a viewer needs: every robot's pose after each update, its path every
// 10 s ending on the trajectory the server wrote, the loop and range edges, and the map.
void check_recording(const std::string& live, const std::string& replayed, int robots) {
  const std::string recording = live + "/mission.mcap";
  EXPECT_EQ(bytes_of(recording), bytes_of(replayed + "/mission.mcap")) << "the replay recorded another file";

  const auto reader = colrio::bag::open_mcap(recording);
  std::map<std::string, std::string> types;
  for (const auto& t : reader->topics()) types[t.name] = t.type;
  EXPECT_EQ(types["/colrio/map"], "sensor_msgs/msg/PointCloud2");
  EXPECT_EQ(types["/colrio/graph"], "visualization_msgs/msg/MarkerArray");
  std::map<std::string, long> count;
  std::map<std::string, std::vector<std::uint8_t>> last;
  colrio::bag::BagMessage m;
  std::int64_t previous_ns = 0;
  while (reader->next(m)) {
    const std::string& topic = reader->topics()[m.topic].name;
    ++count[topic];
    last[topic] = m.data;
    EXPECT_GE(m.receive_time_ns, previous_ns) << "log times go back at " << topic;
    previous_ns = m.receive_time_ns;
  }
  const auto summary = summary_of(live);
  const long updates = summary["backend"]["updates"].get<long>();
  long messages = 0;
  for (const auto& [topic, n] : count) messages += n;
  EXPECT_EQ(summary["view"]["recorded"].get<long>(), messages);
  // Poses after every update and the final solve (the first robot's from the first update on);
  // paths, graph and map every 10 s of the 45 s and after the final solve.
  long most_poses = 0;
  for (int r = 0; r < robots; ++r) most_poses = std::max(most_poses, count["/colrio/robot_" + std::to_string(r) + "/pose"]);
  EXPECT_EQ(most_poses, updates + 1);
  EXPECT_GE(count["/colrio/graph"], 5);
  EXPECT_LE(count["/colrio/graph"], 6);
  EXPECT_EQ(count["/colrio/map"], count["/colrio/graph"]);
  for (int r = 0; r < robots; ++r) {
    const std::string prefix = "/colrio/robot_" + std::to_string(r);
    EXPECT_EQ(types[prefix + "/path"], "nav_msgs/msg/Path");
    EXPECT_GT(count[prefix + "/path"], 0) << prefix;
    const colrio::bag::Path path = colrio::bag::decode_path(last[prefix + "/path"].data(), last[prefix + "/path"].size());
    const colrio::io::Trajectory written = colrio::io::read_tum(live + "/robot_" + std::to_string(r) + ".tum");
    ASSERT_EQ(path.poses.size(), written.size()) << prefix << ": the last path is not the final trajectory";
    // robot_<id>.tum is in the world frame once aligned, else in its odometry frame: so is the path.
    const bool aligned = summary["robots"][std::to_string(r)]["aligned"].get<bool>();
    EXPECT_EQ(path.header.frame_id, aligned ? "colrio/world" : "robot_" + std::to_string(r) + "/odom");
    for (std::size_t i = 0; i < path.poses.size(); ++i)
      EXPECT_LT((path.poses[i].pose.position - written.poses[i].translation()).norm(), 1e-6) << prefix << " pose " << i;
    const colrio::bag::PoseStamped pose =
        colrio::bag::decode_pose_stamped(last[prefix + "/pose"].data(), last[prefix + "/pose"].size());
    EXPECT_EQ(pose.header.stamp_ns, path.poses.back().header.stamp_ns);
  }
  const colrio::bag::MarkerArray graph =
      colrio::bag::decode_marker_array(last["/colrio/graph"].data(), last["/colrio/graph"].size());
  std::map<std::string, std::size_t> edges;
  for (const auto& marker : graph.markers) edges[marker.ns] = marker.points.size() / 2;
  EXPECT_EQ(graph.markers.size(), 3u);
  // Every range factor of positive weight (ranges wait for both robots to be aligned), as
  // ranges.csv lists them; loops drawn are the accepted ones between aligned robots.
  std::size_t ranges = 0;
  {
    std::ifstream csv(live + "/ranges.csv");
    std::string line;
    std::getline(csv, line);
    while (std::getline(csv, line)) {
      const auto weight_end = line.rfind(','), weight_start = line.rfind(',', weight_end - 1);
      if (std::stod(line.substr(weight_start + 1, weight_end - weight_start - 1)) > 0.0) ++ranges;
    }
  }
  EXPECT_EQ(edges["uwb_ranges"], ranges);
  const auto& loops = summary["backend"]["loops"];
  EXPECT_LE(edges["inter_robot_loops"], loops["inter_accepted"].get<std::size_t>());
  EXPECT_LE(edges["intra_robot_loops"], loops["intra_accepted"].get<std::size_t>());
  const colrio::bag::PointCloud2 map =
      colrio::bag::decode_point_cloud2(colrio::bag::Serialization::Cdr, last["/colrio/map"].data(), last["/colrio/map"].size());
  EXPECT_EQ(map.header.frame_id, "colrio/world");
  EXPECT_GT(map.width, 1000u);
  EXPECT_LT(map.width, colrio::io::read_pcd(live + "/map.pcd").size()) << "the viewers' map is coarser than map.pcd";
  std::printf("recording: %ld updates, %ld maps of %u points, %zu loops and %zu ranges drawn, %zu bytes\n", updates,
              count["/colrio/map"], map.width, edges["inter_robot_loops"] + edges["intra_robot_loops"],
              edges["uwb_ranges"], bytes_of(recording).size());
}

// Bad journals and flag combinations end clearly.
void check_bad_journals(const std::string& live, const std::function<std::string(const std::string&)>& out, long sent) {
  const auto bytes = bytes_of(live + "/backend_journal.bin");
  const std::string copy = out("copy");
  std::filesystem::create_directories(copy);
  auto write_copy = [&](const std::vector<char>& b) {
    std::ofstream(copy + "/backend_journal.bin", std::ios::binary | std::ios::trunc)
        .write(b.data(), static_cast<std::streamsize>(b.size()));
  };
  // Killed mid-record: replayed up to the last complete record, with a warning.
  write_copy(std::vector<char>(bytes.begin(), bytes.begin() + static_cast<long>(bytes.size() * 2 / 3)));
  ASSERT_EQ(run_server({"--replay", copy, "--out", out("cut")}, out("cut.log")), 0) << read_file(out("cut.log"));
  EXPECT_NE(read_file(out("cut.log")).find("is cut short"), std::string::npos) << read_file(out("cut.log"));
  EXPECT_LT(summary_of(out("cut"))["keyframes"].get<long>(), sent);
  EXPECT_FALSE(summary_of(out("cut"))["replay"]["complete"].get<bool>());
  // A flipped byte: an error naming the file and the record.
  auto flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x20;
  write_copy(flipped);
  EXPECT_EQ(run_server({"--replay", copy, "--out", out("flipped")}, out("flipped.log")), 1);
  const std::string error = read_file(out("flipped.log"));
  EXPECT_NE(error.find("journal '" + copy + "/backend_journal.bin': record "), std::string::npos) << error;
  // --replay takes no DDS or mapper flag (the journal's header has the settings) and needs --out.
  EXPECT_NE(run_server({"--replay", live, "--out", out("x"), "--domain", "3"}, out("x.log")), 0);
  EXPECT_NE(read_file(out("x.log")).find("excludes"), std::string::npos) << read_file(out("x.log"));
  EXPECT_NE(run_server({"--replay", live, "--out", out("y"), "--no-loops"}, out("y.log")), 0);
  EXPECT_NE(run_server({"--replay", live, "--out", out("v"), "--map-format", "las"}, out("v.log")), 0);
  EXPECT_NE(run_server({"--replay", live}, out("z.log")), 0);
  EXPECT_NE(read_file(out("z.log")).find("--replay needs --out"), std::string::npos) << read_file(out("z.log"));
  EXPECT_EQ(run_server({"--replay", live, "--out", live}, out("w.log")), 1);
  EXPECT_NE(read_file(out("w.log")).find("replayed directory"), std::string::npos) << read_file(out("w.log"));
}

/// One mission for the suite: the dataset simulated, the server and the robots run to the robots'
/// end, the server stopped by SIGTERM once it has taken every keyframe sent.
class Replay : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = colrio::test::make_temp_dir("colrio_replay_");
    failure_ = run_mission();
  }

  // The simulated dataset is most of the directory's bytes (some 300 MB); the logs and outputs stay.
  static void TearDownTestSuite() { std::filesystem::remove_all(dir_ + "/ugv3_campus"); }

  void SetUp() override { ASSERT_TRUE(failure_.empty()) << failure_; }

  static std::string run_mission() {
    const std::string dataset = colrio::test::simulate_campus(dir_, kSeconds);
    if (dataset.empty()) return "colrio_sim failed: " + read_file(dir_ + "/sim.log");
    // The live server writes to dir_/server, live().
    colrio::test::Swarm swarm(dir_, dataset, kRobots, {"--record", dir_ + "/server/mission.mcap"});
    sent_ = colrio::test::wait_for_robots(dir_, kRobots);
    if (sent_ < 0) return "the robots did not finish: " + read_file(dir_ + "/robot0.log");
    if (!wait_until([&] { return colrio::test::journal_lines(dir_) >= sent_; }, 30s))
      return "the server did not take every keyframe: " + read_file(dir_ + "/server.log");
    return swarm.stop(dir_);
  }

  static std::string live() { return dir_ + "/server"; }
  static std::string out(const std::string& name) { return dir_ + "/" + name; }

  static inline std::string dir_, failure_;
  static inline long sent_ = 0;
};

}  // namespace

TEST_F(Replay, TheLiveRunAndItsReplaysAgreeAndBadJournalsEndClearly) {
  const std::string journal = live() + "/backend_journal.bin";
  ASSERT_GT(std::filesystem::file_size(journal), 0u);
  // Replay b writes its map through pcl::io (--map-format): the same points as a's.
  ASSERT_EQ(run_server({"--replay", live(), "--out", out("a"), "--record", out("a") + "/mission.mcap"}, out("a.log")), 0)
      << read_file(out("a.log"));
  ASSERT_EQ(run_server({"--replay", live(), "--out", out("b"), "--map-format", "pcd-compressed"}, out("b.log")), 0)
      << read_file(out("b.log"));
  EXPECT_NE(read_file(out("a") + ".log").find("replay: 100 %"), std::string::npos) << read_file(out("a") + ".log");

  std::vector<std::string> files{"graph.g2o", "ranges.csv"};
  for (int r = 0; r < kRobots; ++r) files.push_back("robot_" + std::to_string(r) + ".tum");
  for (const auto& file : files) {
    const auto a = bytes_of(out("a") + "/" + file);
    EXPECT_FALSE(a.empty()) << file;
    EXPECT_EQ(a, bytes_of(out("b") + "/" + file)) << file << " differs between two replays";
    EXPECT_EQ(a, bytes_of(live() + "/" + file)) << file << " differs between the live run and its replay";
  }
  const colrio::geometry::PointCloud map = colrio::io::read_pcd(out("a") + "/map.pcd");
  ASSERT_GT(map.size(), 1000u);
  colrio::io::PcdReadInfo info;
  const colrio::geometry::PointCloud compressed = colrio::io::read_pcd(out("b") + "/map.pcd", &info);
  EXPECT_EQ(info.data_format, "binary_compressed");
  EXPECT_EQ(compressed.xyz, map.xyz);
  EXPECT_EQ(compressed.intensity, map.intensity);
  EXPECT_EQ(bytes_of(out("a") + "/map.pcd"), bytes_of(live() + "/map.pcd"));
  // ... and --map-format ply writes map.ply (binary PLY) instead of map.pcd.
  ASSERT_EQ(run_server({"--replay", live(), "--out", out("c"), "--map-format", "ply"}, out("c.log")), 0)
      << read_file(out("c.log"));
  const std::string ply = read_file(out("c") + "/map.ply");
  EXPECT_EQ(ply.rfind("ply\nformat binary_little_endian 1.0", 0), 0u) << ply.substr(0, 80);
  EXPECT_NE(ply.find("element vertex " + std::to_string(map.size()) + "\n"), std::string::npos) << ply.substr(0, 300);
  EXPECT_FALSE(std::filesystem::exists(out("c") + "/map.pcd"));

  const auto live_summary = summary_of(live()), replayed = summary_of(out("a"));
  EXPECT_EQ(replayed["keyframes"], sent_);
  EXPECT_EQ(replayed["keyframes"], live_summary["keyframes"]);
  EXPECT_EQ(replayed["ranges"], live_summary["ranges"]);
  EXPECT_GT(replayed["backend"]["updates"].get<long>(), 0);
  EXPECT_EQ(replayed["backend"], live_summary["backend"]);
  EXPECT_TRUE(replayed["replay"]["complete"].get<bool>());
  EXPECT_FALSE(replayed.contains("traffic"));  // live only
  for (auto& [id, robot] : live_summary["robots"].items()) {
    nlohmann::json expected = robot;
    expected.erase("alive");            // live only
    expected.erase("clock_offset_ms");  // live only: from the robots' statuses
    EXPECT_EQ(replayed["robots"][id], expected) << "robot " << id;
  }
  // In this test, since each test of the suite runs in its own process and costs a mission (36 s):
  check_recording(live(), out("a"), kRobots);
  check_bad_journals(live(), out, sent_);
}
