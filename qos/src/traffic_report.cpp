#include "colrio/qos/traffic_report.hpp"

namespace colrio::qos {

nlohmann::json traffic_json(const Traffic& traffic) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& t : traffic.snapshot())
    out.push_back({{"topic", t.topic}, {"bytes_sent", t.bytes_sent}, {"samples_sent", t.samples_sent},
                   {"bytes_received", t.bytes_received}, {"samples_received", t.samples_received}});
  return out;
}

nlohmann::json link_json(const ImpairedLink* link) {
  if (!link) return nullptr;
  const LinkCounters c = link->counters();
  return {{"spec", link->config().to_string()}, {"sent", c.sent},           {"bytes_sent", c.bytes_sent},
          {"dropped_loss", c.dropped_loss},      {"dropped_queue", c.dropped_queue}, {"delayed", c.delayed},
          {"discarded_at_stop", c.discarded_at_stop}};
}

}  // namespace colrio::qos
