#include "server_config.hpp"

#include <cmath>
#include <limits>

#include <colrio/qos/config.hpp>

#include "backend_outputs.hpp"

namespace colrio::server {

ServerConfig load_server_config(const std::string& path) {
  ServerConfig config;
  config.dds.name = "central_server";
  auto root = qos::ConfigReader::from_file(path);
  qos::read_participant_config(root.section("dds"), config.dds);
  root.read("out_dir", config.out_dir);
  root.read("status_period_s", config.status_period_s);
  root.read("clock_warn_ms", config.clock_warn_ms);
  std::uint32_t capacity = static_cast<std::uint32_t>(config.queue_capacity);
  root.read("queue_capacity", capacity);
  config.queue_capacity = capacity;
  auto backend = root.section("backend");
  backend.read("loops", config.loops);
  backend.read("ranges", config.ranges);
  backend.read("calibrate_noise", config.calibrate_noise);
  backend.read("update_keyframes_per_robot", config.update_keyframes_per_robot);
  backend.read("dataset", config.dataset_dir);
  backend.read("setup", config.setup_file);
  backend.read("map_voxel_m", config.map_voxel_m);
  backend.read("map_format", config.map_format);
  backend.read("restart_root_wait_s", config.restart_root_wait_s);
  backend.read("cloud_wait_s", config.cloud_wait_s);
  double max_gap = std::numeric_limits<double>::quiet_NaN();  // NaN: absent
  backend.read("uwb_max_rssi_gap_db", max_gap);
  if (!std::isnan(max_gap)) {
    if (!(max_gap >= 0.0 && std::isfinite(max_gap)))
      throw qos::ConfigError("config '" + path + "': key 'backend.uwb_max_rssi_gap_db': must be a finite number >= 0");
    config.uwb_max_rssi_gap_db = max_gap;
  }
  try {
    backend.reject_unknown_keys();
  } catch (const qos::ConfigError& e) {
    const std::string message = e.what();
    if (message.find("key 'backend.update_period_s'") != std::string::npos)
      throw qos::ConfigError(message + "; it was replaced by backend.update_keyframes_per_robot (the back end now "
                                       "updates after that many keyframes per robot, not every so many seconds)");
    if (message.find("key 'backend.uwb_min_quality'") != std::string::npos)
      throw qos::ConfigError(message + "; it was replaced by backend.uwb_max_rssi_gap_db (ranges now carry the "
                                       "radio's fp_rssi and rx_rssi, not a signal quality)");
    throw;
  }
  auto view = root.section("view");
  view.read("map_voxel_m", config.view.map_voxel_m);
  view.read("period_s", config.view.period_s);
  view.reject_unknown_keys();
  if (!(config.view.map_voxel_m > 0.0))
    throw qos::ConfigError("config '" + path + "': key 'view.map_voxel_m': must be positive");
  if (!(config.view.period_s >= 0.0))
    throw qos::ConfigError("config '" + path + "': key 'view.period_s': must not be negative");
  root.read("record", config.record_path);
  auto limits = root.section("limits");
  limits.read("max_robots", config.limits.max_robots);
  limits.read("max_cloud_points", config.limits.max_cloud_points);
  limits.read("max_cloud_bytes", config.limits.max_cloud_bytes);
  limits.read("max_descriptor_bytes", config.limits.max_descriptor_bytes);
  limits.read("max_ranges_per_batch", config.limits.max_ranges_per_batch);
  limits.reject_unknown_keys();
  root.reject_unknown_keys();
  if (config.limits.max_robots == 0 || config.limits.max_robots >= 65535)
    throw qos::ConfigError("config '" + path + "': key 'limits.max_robots': must be in 1..65534");
  if (!(config.status_period_s > 0.0))
    throw qos::ConfigError("config '" + path + "': key 'status_period_s': must be positive");
  if (!(config.clock_warn_ms > 0.0))
    throw qos::ConfigError("config '" + path + "': key 'clock_warn_ms': must be positive");
  if (config.update_keyframes_per_robot == 0)
    throw qos::ConfigError("config '" + path + "': key 'backend.update_keyframes_per_robot': must be positive");
  if (!(config.cloud_wait_s >= 0.0) || config.cloud_wait_s > 60.0)
    throw qos::ConfigError("config '" + path + "': key 'backend.cloud_wait_s': must be in [0, 60] s");
  if (!(config.restart_root_wait_s >= 0.0) || config.restart_root_wait_s > 3600.0)
    throw qos::ConfigError("config '" + path + "': key 'backend.restart_root_wait_s': must be in [0, 3600] s");
  if (!(config.map_voxel_m > 0.0))
    throw qos::ConfigError("config '" + path + "': key 'backend.map_voxel_m': must be positive");
  try {
    (void)parse_map_format(config.map_format);
  } catch (const std::invalid_argument& e) {
    throw qos::ConfigError("config '" + path + "': key 'backend.map_format': " + e.what());
  }
  if (config.queue_capacity == 0)
    throw qos::ConfigError("config '" + path + "': key 'queue_capacity': must be positive");
  return config;
}

}  // namespace colrio::server
