// colrio_bench bag: how fast a bag is read and decoded into what the odometry takes, on one core:
// every PointCloud2 to an io::LidarFrame, every Imu to an io::ImuSample, every LinkTrack message to
// its ranges, as robot_node --bag does. Other topics are read and left undecoded. Each pass opens
// the bag anew (the page cache is warm after the first: the figure is the reader's and decoders'
// speed, not the disk's).
#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>
#include <vector>

#include "bench_command.hpp"
#include "colrio/bag/bag_reader.hpp"
#include "colrio/bag/messages.hpp"

namespace {

using namespace colrio;
using namespace colrio::bench;

struct Pass {
  double seconds = 0.0;
  std::uint64_t bytes = 0, messages = 0, clouds = 0, imu = 0, ranges = 0, points = 0;
};

Pass read_once(const std::string& path) {
  const auto start = Clock::now();
  auto bag = bag::open_bag(path);
  Pass pass;
  bag::BagMessage m;
  bag::PointCloud2 cloud;  // buffers reused sweep after sweep, as robot_node's stream does
  io::LidarFrame frame;
  while (bag->next(m)) {
    const bag::TopicInfo& topic = bag->topics()[m.topic];
    ++pass.messages;
    pass.bytes += m.data.size();
    if (topic.type == "sensor_msgs/msg/PointCloud2") {
      bag::decode_point_cloud2(topic.serialization, m.data.data(), m.data.size(), cloud);
      bag::to_lidar_frame(cloud, bag::cloud_layout(cloud), 0.1, frame);
      pass.points += frame.cloud.size();
      ++pass.clouds;
    } else if (topic.type == "sensor_msgs/msg/Imu") {
      bag::to_imu_sample(bag::decode_imu(topic.serialization, m.data.data(), m.data.size()));
      ++pass.imu;
    } else if (topic.type == "std_msgs/msg/Float64MultiArray") {
      pass.ranges += bag::range_frame_from_multi_array(
                         bag::decode_float64_multi_array(topic.serialization, m.data.data(), m.data.size()))
                         .ranges.size();
    } else if (topic.type == "nlink_parser/msg/LinktrackNodeframe2") {
      pass.ranges += bag::range_frame_from_nodeframe2(
                         bag::decode_linktrack_nodeframe2(topic.serialization, m.data.data(), m.data.size()), 0)
                         .ranges.size();
    }
  }
  pass.seconds = 1e-3 * ms_since(start);
  return pass;
}

int run(int argc, char** argv) {
  CLI::App app{"colrio_bench bag: read + decode throughput of a bag (every cloud, IMU and range message)"};
  std::string path;
  int repeats = 5;
  app.add_option("--path", path, "rosbag2 directory, .db3, .mcap or ROS 1 .bag")->required();
  app.add_option("--repeats", repeats, "passes over the bag; the figures are their medians (default 5)")
      ->check(CLI::Range(1, 1000));
  CLI11_PARSE(app, argc, argv);
  return run_and_print("bag", [&] {
    std::vector<double> mb_per_s, messages_per_s;
    Pass last;
    for (int i = 0; i < repeats; ++i) {
      last = read_once(path);
      mb_per_s.push_back(1e-6 * static_cast<double>(last.bytes) / last.seconds);
      messages_per_s.push_back(static_cast<double>(last.messages) / last.seconds);
    }
    return nlohmann::json{{"path", path}, {"repeats", repeats}, {"mb_per_s", median(mb_per_s)},
                          {"messages_per_s", median(messages_per_s)}, {"bytes", last.bytes},
                          {"messages", last.messages}, {"clouds", last.clouds}, {"points", last.points},
                          {"imu", last.imu}, {"ranges", last.ranges}};
  });
}

}  // namespace

COLRIO_BENCH_COMMAND("bag", "bag read + decode throughput on one core: mb_per_s, messages_per_s (--path P)", run);
