#include "mapper_settings.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>

#include <colrio/bag/dataset_setup.hpp>
#include <colrio/io/dataset.hpp>

namespace colrio::server {

MapperSettings mapper_settings(const ServerConfig& config) {
  MapperSettings s;
  s.loops = config.loops;
  s.ranges = config.ranges;
  s.calibrate_noise = config.calibrate_noise;
  s.uwb_max_rssi_gap_db = config.uwb_max_rssi_gap_db;
  s.update_keyframes_per_robot = config.update_keyframes_per_robot;
  s.map_voxel_m = config.map_voxel_m;
  s.view = config.view;
  s.limits = config.limits;
  s.antennas = config.antennas;
  // Calibration only: antenna lever arms and the LiDAR's origin, from a dataset or a bag's setup.
  std::vector<io::RobotInfo> calibrated;
  if (!config.dataset_dir.empty() && !config.setup_file.empty())
    throw std::runtime_error("give the robots' calibration by a dataset or by a setup file, not both");
  if (!config.dataset_dir.empty()) calibrated = io::read_metadata(config.dataset_dir).robots;
  if (!config.setup_file.empty())
    for (const auto& robot : bag::read_setup(config.setup_file).robots) calibrated.push_back(robot.info);
  for (const auto& robot : calibrated) s.antennas[static_cast<std::uint16_t>(robot.id)] = robot.antenna;
  if (!calibrated.empty()) s.sensor_origin = calibrated.front().body_T_lidar.translation();
  return s;
}

backend::SwarmMapperConfig to_mapper_config(const MapperSettings& s) {
  backend::SwarmMapperConfig mapper;
  mapper.loops = s.loops;
  mapper.ranges = s.ranges;
  mapper.calibrate_noise = s.calibrate_noise;
  if (s.uwb_max_rssi_gap_db) mapper.max_rssi_gap_db = static_cast<float>(*s.uwb_max_rssi_gap_db);
  if (s.sensor_origin) mapper.verification.sensor_origin = *s.sensor_origin;
  mapper.antennas = s.antennas;
  return mapper;
}

namespace {

nlohmann::json vector_json(const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

const nlohmann::json& member(const nlohmann::json& object, const std::string& key, const std::string& where) {
  if (!object.is_object() || !object.contains(key)) throw std::runtime_error("settings: key '" + where + key + "' is missing");
  return object.at(key);
}

template <class T>
T get(const nlohmann::json& object, const std::string& key, const std::string& where = "") {
  const nlohmann::json& v = member(object, key, where);
  try {
    if constexpr (std::is_same_v<T, bool>) {
      if (!v.is_boolean()) throw std::runtime_error("not true or false");
    } else if constexpr (std::is_integral_v<T>) {
      if (!v.is_number_unsigned() || v.get<std::uint64_t>() > std::numeric_limits<T>::max())
        throw std::runtime_error("not an integer in range");
    } else {
      if (!v.is_number() || !std::isfinite(v.get<double>())) throw std::runtime_error("not a finite number");
    }
    return v.get<T>();
  } catch (const std::exception& e) {
    throw std::runtime_error("settings: key '" + where + key + "': " + e.what());
  }
}

Eigen::Vector3d vector_from(const nlohmann::json& v, const std::string& key) {
  if (!v.is_array() || v.size() != 3) throw std::runtime_error("settings: key '" + key + "': not 3 numbers");
  Eigen::Vector3d out;
  for (int i = 0; i < 3; ++i) {
    if (!v[i].is_number() || !std::isfinite(v[i].get<double>()))
      throw std::runtime_error("settings: key '" + key + "': not 3 finite numbers");
    out[i] = v[i].get<double>();
  }
  return out;
}

}  // namespace

nlohmann::json to_json(const MapperSettings& s) {
  nlohmann::json antennas = nlohmann::json::object();
  for (const auto& [robot, lever] : s.antennas) antennas[std::to_string(robot)] = vector_json(lever);
  return {{"loops", s.loops},
          {"ranges", s.ranges},
          {"calibrate_noise", s.calibrate_noise},
          {"uwb_max_rssi_gap_db", s.uwb_max_rssi_gap_db ? nlohmann::json(*s.uwb_max_rssi_gap_db) : nlohmann::json()},
          {"antennas", antennas},
          {"sensor_origin", s.sensor_origin ? vector_json(*s.sensor_origin) : nlohmann::json()},
          {"update_keyframes_per_robot", s.update_keyframes_per_robot},
          {"map_voxel_m", s.map_voxel_m},
          {"view", {{"map_voxel_m", s.view.map_voxel_m}, {"period_s", s.view.period_s}}},
          {"limits",
           {{"max_robots", s.limits.max_robots},
            {"max_cloud_points", s.limits.max_cloud_points},
            {"max_cloud_bytes", s.limits.max_cloud_bytes},
            {"max_descriptor_bytes", s.limits.max_descriptor_bytes},
            {"max_ranges_per_batch", s.limits.max_ranges_per_batch}}}};
}

MapperSettings mapper_settings_from_json(const nlohmann::json& j) {
  MapperSettings s;
  s.loops = get<bool>(j, "loops");
  s.ranges = get<bool>(j, "ranges");
  // Absent from journals written before the key: their servers calibrated.
  s.calibrate_noise = j.contains("calibrate_noise") ? get<bool>(j, "calibrate_noise") : true;
  if (!member(j, "uwb_max_rssi_gap_db", "").is_null()) s.uwb_max_rssi_gap_db = get<double>(j, "uwb_max_rssi_gap_db");
  const nlohmann::json& antennas = member(j, "antennas", "");
  if (!antennas.is_object()) throw std::runtime_error("settings: key 'antennas': not an object of robot ids");
  for (const auto& [id, lever] : antennas.items()) {
    std::size_t used = 0;
    unsigned long robot = 0;
    try {
      robot = std::stoul(id, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != id.size() || robot > 65535) throw std::runtime_error("settings: key 'antennas." + id + "': not a robot id");
    s.antennas[static_cast<std::uint16_t>(robot)] = vector_from(lever, "antennas." + id);
  }
  if (!member(j, "sensor_origin", "").is_null()) s.sensor_origin = vector_from(j.at("sensor_origin"), "sensor_origin");
  s.update_keyframes_per_robot = get<std::uint32_t>(j, "update_keyframes_per_robot");
  s.map_voxel_m = get<double>(j, "map_voxel_m");
  if (j.contains("view")) {  // absent from journals written before the view existed: its defaults
    const nlohmann::json& view = member(j, "view", "");
    s.view.map_voxel_m = get<double>(view, "map_voxel_m", "view.");
    s.view.period_s = get<double>(view, "period_s", "view.");
  }
  const nlohmann::json& limits = member(j, "limits", "");
  s.limits.max_robots = get<std::uint16_t>(limits, "max_robots", "limits.");
  s.limits.max_cloud_points = get<std::uint32_t>(limits, "max_cloud_points", "limits.");
  s.limits.max_cloud_bytes = get<std::uint32_t>(limits, "max_cloud_bytes", "limits.");
  s.limits.max_descriptor_bytes = get<std::uint32_t>(limits, "max_descriptor_bytes", "limits.");
  s.limits.max_ranges_per_batch = get<std::uint32_t>(limits, "max_ranges_per_batch", "limits.");
  if (s.update_keyframes_per_robot == 0) throw std::runtime_error("settings: key 'update_keyframes_per_robot': must be positive");
  if (!(s.map_voxel_m > 0.0)) throw std::runtime_error("settings: key 'map_voxel_m': must be positive");
  if (!(s.view.map_voxel_m > 0.0)) throw std::runtime_error("settings: key 'view.map_voxel_m': must be positive");
  if (!(s.view.period_s >= 0.0)) throw std::runtime_error("settings: key 'view.period_s': must not be negative");
  return s;
}

}  // namespace colrio::server
