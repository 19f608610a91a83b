#pragma once
#include <string>

#include <colrio/qos/participant.hpp>

#include "validation.hpp"

namespace colrio::server {

struct ServerConfig {
  qos::ParticipantConfig dds;
  ValidationLimits limits;
  std::string out_dir = "server_out";   ///< trajectories, journal and summary go here
  double status_period_s = 1.0;         ///< NodeStatus and status.csv cadence
  std::size_t queue_capacity = 64;      ///< keyframes held between the DDS listener and the worker
};

/// Reads a server YAML file (see deploy/config/server.yaml); throws qos::ConfigError.
ServerConfig load_server_config(const std::string& path);

}  // namespace colrio::server
