#pragma once
#include <map>
#include <optional>
#include <string>

#include <Eigen/Core>

#include <colrio/qos/participant.hpp>

#include "validation.hpp"
#include "view_settings.hpp"

namespace colrio::server {

struct ServerConfig {
  qos::ParticipantConfig dds;
  ValidationLimits limits;
  std::string out_dir = "server_out";   ///< trajectories, journals and summary go here
  double status_period_s = 1.0;         ///< NodeStatus and status.csv cadence
  /// Milliseconds a robot's clock may be off the server's before a warning (clock_offsets.hpp):
  /// 20 ms is 2 cm of a robot at 1 m/s, what a range or keyframe stamp may be wrong by unnoticed.
  double clock_warn_ms = 20.0;
  std::size_t queue_capacity = 64;      ///< pose parts, clouds and range batches (each) held between the DDS listener and the worker
  // Back-end (core/backend/swarm_mapper.hpp).
  bool loops = true;                    ///< place recognition and loop closures
  bool ranges = true;                   ///< UWB range factors
  /// Re-estimate the odometry's and the loops' noise from the residuals
  /// (backend::SwarmMapperConfig::calibrate_noise).
  bool calibrate_noise = false;
  /// The back end updates (loops, ranges, robust solve) after every K keyframes it takes in, K =
  /// the robots that have sent a keyframe so far times this: by the input's order, not the clock,
  /// so a replay of the journal updates where the live server did. 1: about one update per
  /// keyframe period of each robot (a keyframe per metre, a second or so), the cadence the
  /// mapper's solve budget is set for; more trades correction latency for less solving.
  std::uint32_t update_keyframes_per_robot = 1;
  /// Seconds a due update waits for the clouds announced by the keyframes fed since the last one
  /// (a keyframe comes in two parts, its pose first). On a clean link a cloud follows its pose by
  /// its time through the flow controller (0.3 s for 15 kB at 60 kB/s), so the update sees the
  /// keyframes whole, as when they were one sample; on a bad link the update goes on without
  /// them and the clouds join at the next. The journal marks where it ran, so replays agree.
  double cloud_wait_s = 1.0;
  /// Seconds a restarted server that cannot resume its journal (an out_dir with world_root.json
  /// but no journal written with these settings) holds the input back until a keyframe of that
  /// run's world robot arrives, so that robot is the world again and the robots' live world poses
  /// stay in one frame. The robots' writers hand their histories again on restart, within a
  /// second or two on a clean link; a world robot that has
  /// gone (or restarted, a new session) never comes, and after this the server takes what came.
  double restart_root_wait_s = 10.0;
  /// Dataset whose dataset.yaml, or a bag's setup file (deploy/datasets/*.yaml), gives the robots'
  /// UWB antenna lever arms and the LiDAR's origin (calibration only; at most one of the two).
  std::string dataset_dir;
  std::string setup_file;
  std::map<std::uint16_t, Eigen::Vector3d> antennas;  ///< and those of dataset_dir or setup_file (mapper_settings.hpp)
  double map_voxel_m = 0.2;             ///< resolution of the merged map written on shutdown
  std::string map_format = "pcd";       ///< its file (backend_outputs.hpp, MapFormat): pcd, pcd-compressed or ply
  ViewSettings view;                    ///< the viewers' map (YAML section `view`)
  /// An MCAP recording of the swarm view (mission_recording.hpp); empty: none.
  std::string record_path;
  /// dB: ranges whose radio reports rx_rssi - fp_rssi above this are dropped as likely
  /// non-line-of-sight; unset: the mapper's default (SwarmMapperConfig::max_rssi_gap_db).
  std::optional<double> uwb_max_rssi_gap_db;
};

/// Reads a server YAML file (see deploy/config/server.yaml); throws qos::ConfigError.
ServerConfig load_server_config(const std::string& path);

}  // namespace colrio::server
