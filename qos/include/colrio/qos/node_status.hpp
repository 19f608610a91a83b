#pragma once
// Builds the NodeStatus every process publishes: CPU, memory and per-topic traffic, plus named
// counters. The bounds of the IDL sequences are respected here, once, for every node.
#include <cstdint>
#include <string>

#include <colrio/msgs/NodeStatus.h>

#include "colrio/qos/process_stats.hpp"
#include "colrio/qos/traffic.hpp"

namespace colrio::qos {

msgs::NodeStatus make_node_status(std::uint16_t node_id, std::uint32_t session_id, ProcessStats& process,
                                  const Traffic& traffic);

/// Appends a counter; counters beyond the IDL bound (64) are left out.
void add_counter(msgs::NodeStatus& status, const std::string& name, std::uint64_t value);

}  // namespace colrio::qos
