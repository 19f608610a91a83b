#pragma once
// Builds the NodeStatus every process publishes: CPU, memory and per-topic traffic, plus named
// counters. The bounds of the IDL sequences are respected here, once, for every node.
#include <cstdint>
#include <string>

#include <colrio/msgs/NodeStatus.h>

#include "colrio/qos/impaired_transport.hpp"
#include "colrio/qos/process_stats.hpp"
#include "colrio/qos/traffic.hpp"

namespace colrio::qos {

/// A session id for a process start: random, never 0. A robot's tells its keyframes of this run
/// from an earlier run's; the server's tells its corrections from a restarted server's.
std::uint32_t new_session_id();

msgs::NodeStatus make_node_status(std::uint16_t node_id, std::uint32_t session_id, ProcessStats& process,
                                  const Traffic& traffic);

/// Appends a counter; counters beyond the IDL bound (64) are left out.
void add_counter(msgs::NodeStatus& status, const std::string& name, std::uint64_t value);

/// The link impairment's counters (link.sent, link.bytes_sent, link.dropped_loss, link.dropped_queue, link.delayed)
/// when `link` is set (participant_link), so an experiment shows what the link did.
void add_link_counters(msgs::NodeStatus& status, const ImpairedLink* link);
/// One line for the log: "sent N datagrams (B bytes), M lost, Q dropped by the rate cap, D delayed".
std::string describe_link(const ImpairedLink& link);

}  // namespace colrio::qos
