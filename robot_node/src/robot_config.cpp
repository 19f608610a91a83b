#include "robot_config.hpp"

#include <colrio/qos/config.hpp>

namespace colrio::robot {

RobotConfig load_robot_config(const std::string& path) {
  RobotConfig config;
  auto root = qos::ConfigReader::from_file(path);
  root.read("robot_id", config.robot_id);
  qos::read_participant_config(root.section("dds"), config.dds);
  root.read("source", config.source);
  auto gen = root.section("generator");
  gen.read("keyframes", config.generator.keyframes);
  gen.read("points", config.generator.points);
  gen.read("rate_hz", config.generator.rate_hz);
  gen.read("robots", config.generator.robots);
  gen.reject_unknown_keys();
  auto ds = root.section("dataset");
  ds.read("dir", config.dataset.dir);
  ds.read("bag", config.dataset.bag);
  ds.read("setup", config.dataset.setup);
  ds.read("robot", config.dataset.robot_name);
  ds.read("namespace", config.dataset.ros_namespace);
  ds.read("rate_factor", config.dataset.rate_factor);
  ds.read("duration", config.dataset.duration);
  ds.read("scan_voxel", config.dataset.scan_voxel);
  ds.read("use_intensity", config.dataset.use_intensity);
  ds.read("cloud_step_m", config.dataset.cloud_step_m);
  ds.read("send_descriptor", config.dataset.send_descriptor);
  ds.reject_unknown_keys();
  auto sensors = root.section("sensors");
  sensors.read("lidar", config.sensors.lidar);
  sensors.read("imu", config.sensors.imu);
  sensors.read("uwb", config.sensors.uwb);
  sensors.reject_unknown_keys();
  root.read("out_dir", config.out_dir);
  root.read("status_period_s", config.status_period_s);
  root.read("jump_threshold_m", config.jump_threshold_m);
  root.read("world_pose_imu_rate_hz", config.world_pose_imu_rate_hz);
  root.read("feedback", config.feedback);
  root.reject_unknown_keys();
  try {
    check_robot_config(config);
  } catch (const qos::ConfigError& e) {
    throw qos::ConfigError("config '" + path + "': " + e.what());
  }
  return config;
}

void check_robot_config(const RobotConfig& c) {
  if (c.robot_id >= 65535) throw qos::ConfigError("key 'robot_id': 65535 is reserved for the server");
  if (c.source != "generator" && c.source != "dataset" && c.source != "bag" && !c.live())
    throw qos::ConfigError("key 'source': '" + c.source + "' is not a known source (generator, dataset, bag, ros2, "
                           "sensors)");
  if (c.source == "sensors" && (c.sensors.lidar.empty() || c.sensors.imu.empty()))
    throw qos::ConfigError("keys 'sensors.lidar' and 'sensors.imu': required with source 'sensors'");
  if (c.source != "sensors" && !(c.sensors.lidar.empty() && c.sensors.imu.empty() && c.sensors.uwb.empty()))
    throw qos::ConfigError("keys 'sensors.*': only for source 'sensors'");
  if (c.source == "dataset" || c.source == "bag" || c.live()) {
    const auto& d = c.dataset;
    if (c.source == "dataset" && d.dir.empty()) throw qos::ConfigError("key 'dataset.dir': required with source 'dataset'");
    if (c.source == "bag" && (d.bag.empty() || d.setup.empty() || d.robot_name.empty()))
      throw qos::ConfigError("keys 'dataset.bag', 'dataset.setup' and 'dataset.robot': required with source 'bag'");
    if (c.live() && (d.setup.empty() || d.robot_name.empty()))
      throw qos::ConfigError("keys 'dataset.setup' and 'dataset.robot': required with source '" + c.source + "'");
    // Live data comes when it comes: nothing to pace, and no recording to cut.
    if (c.live() && (d.rate_factor != 0.0 || d.duration != 0.0))
      throw qos::ConfigError("keys 'dataset.rate_factor' and 'dataset.duration': only for recordings, not source '" +
                             c.source + "'");
    if (c.source != "ros2" && !d.ros_namespace.empty())
      throw qos::ConfigError("key 'dataset.namespace': only for source 'ros2'");
    if (!(d.rate_factor >= 0.0) || d.rate_factor > 1000.0) throw qos::ConfigError("key 'dataset.rate_factor': must be in [0, 1000]");
    if (!(d.duration >= 0.0)) throw qos::ConfigError("key 'dataset.duration': must be non-negative");
    if (!(d.scan_voxel >= 0.05) || d.scan_voxel > 5.0) throw qos::ConfigError("key 'dataset.scan_voxel': must be in [0.05, 5] m");
    if (!(d.cloud_step_m >= 0.0) || d.cloud_step_m > 1.0) throw qos::ConfigError("key 'dataset.cloud_step_m': must be in [0, 1] m");
  }
  if (!(c.generator.rate_hz > 0.0) || c.generator.rate_hz > 1000.0)
    throw qos::ConfigError("key 'generator.rate_hz': must be in (0, 1000]");
  if (c.generator.points == 0 || c.generator.points > (1u << 20))
    throw qos::ConfigError("key 'generator.points': must be in 1..1048576");
  if (c.source == "generator" && (c.generator.robots == 0 || c.robot_id >= c.generator.robots))
    throw qos::ConfigError("key 'generator.robots': must be greater than robot_id " + std::to_string(c.robot_id));
  if (!(c.status_period_s > 0.0)) throw qos::ConfigError("key 'status_period_s': must be positive");
  if (!(c.jump_threshold_m > 0.0) || c.jump_threshold_m > 1e3)
    throw qos::ConfigError("key 'jump_threshold_m': must be in (0, 1000] m");
  if (!(c.world_pose_imu_rate_hz >= 0.0) || c.world_pose_imu_rate_hz > 10000.0)
    throw qos::ConfigError("key 'world_pose_imu_rate_hz': must be in [0, 10000] Hz");
}

}  // namespace colrio::robot
