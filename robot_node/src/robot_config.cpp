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
  root.read("out_dir", config.out_dir);
  root.read("status_period_s", config.status_period_s);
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
  if (c.source != "generator") throw qos::ConfigError("key 'source': '" + c.source + "' is not a known source (generator)");
  if (!(c.generator.rate_hz > 0.0) || c.generator.rate_hz > 1000.0)
    throw qos::ConfigError("key 'generator.rate_hz': must be in (0, 1000]");
  if (c.generator.points == 0 || c.generator.points > (1u << 20))
    throw qos::ConfigError("key 'generator.points': must be in 1..1048576");
  if (c.generator.robots == 0 || c.robot_id >= c.generator.robots)
    throw qos::ConfigError("key 'generator.robots': must be greater than robot_id " + std::to_string(c.robot_id));
  if (!(c.status_period_s > 0.0)) throw qos::ConfigError("key 'status_period_s': must be positive");
}

}  // namespace colrio::robot
