#pragma once
// What a process sent and received, for its output files at shutdown: the payload per topic
// (serialized samples, as NodeStatus carries them) and, on an impaired link, what went on the wire
// (every datagram: payload, retransmissions, heartbeats, acknowledgements and discovery).
#include <nlohmann/json.hpp>

#include "colrio/qos/impaired_transport.hpp"
#include "colrio/qos/traffic.hpp"

namespace colrio::qos {

/// [{topic, bytes_sent, samples_sent, bytes_received, samples_received}, ...]
nlohmann::json traffic_json(const Traffic& traffic);
/// {spec, sent, bytes_sent, dropped_loss, dropped_queue, delayed, discarded_at_stop}, or null.
nlohmann::json link_json(const ImpairedLink* link);

}  // namespace colrio::qos
