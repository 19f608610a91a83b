#pragma once
// The settings that shape the back end's result, as the server computed them (calibration read
// from --dataset or --setup included), so that a journal of the back end's input carries them and
// a replay needs no other file.
#include <cstdint>
#include <map>
#include <optional>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <colrio/backend/swarm_mapper.hpp>

#include "server_config.hpp"
#include "view_settings.hpp"
#include "validation.hpp"

namespace colrio::server {

struct MapperSettings {
  bool loops = true;
  bool ranges = true;
  bool calibrate_noise = false;
  std::optional<double> uwb_max_rssi_gap_db;               ///< unset: the mapper's default
  std::map<std::uint16_t, Eigen::Vector3d> antennas;       ///< robot id -> UWB lever arm, body frame
  std::optional<Eigen::Vector3d> sensor_origin;            ///< LiDAR origin in the body frame, if calibrated
  std::uint32_t update_keyframes_per_robot = 1;
  double map_voxel_m = 0.2;
  ViewSettings view;  ///< the viewers' map (swarm_view.hpp): journaled so a replay records what the live run did
  ValidationLimits limits;
};

/// From a server configuration; reads the calibration of config.dataset_dir or config.setup_file
/// (throws std::runtime_error when both are given or one cannot be read).
MapperSettings mapper_settings(const ServerConfig& config);

backend::SwarmMapperConfig to_mapper_config(const MapperSettings& settings);

/// JSON text of the settings; doubles round-trip exactly.
nlohmann::json to_json(const MapperSettings& settings);
/// Throws std::runtime_error naming the key that is missing or has the wrong type or value.
MapperSettings mapper_settings_from_json(const nlohmann::json& json);

}  // namespace colrio::server
