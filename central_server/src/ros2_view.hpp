#pragma once
// The swarm view (swarm_view.hpp) as ROS 2 topics: "rt/colrio/map", "rt/colrio/graph",
// "rt/colrio/robot_<id>/path" and ".../pose", as raw CDR (qos/raw_cdr.hpp), so rviz2 or Foxglove on
// a ROS 2 network shows the swarm with no bridge. Writers keep the newest sample, reliable and
// transient local (colrio.ros2.view.writer): a viewer started late gets the map and every path at
// once, and a reader that falls behind is never waited for. Each topic's writer is created on its
// first message (robots join at run time) and kept.
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <colrio/qos/endpoint.hpp>
#include <colrio/qos/raw_cdr.hpp>
#include <colrio/qos/traffic.hpp>

#include "swarm_view.hpp"

namespace colrio::server {

class Ros2View {
 public:
  Ros2View(eprosima::fastdds::dds::DomainParticipant* participant, qos::Traffic& traffic);
  ~Ros2View();
  Ros2View(const Ros2View&) = delete;
  Ros2View& operator=(const Ros2View&) = delete;

  /// True while a reader of the map is matched: a map is made only for someone who takes it.
  bool map_wanted() const;
  /// Publishes each message on its topic; returns how many DDS refused.
  std::size_t publish(std::vector<ViewMessage>& messages);

 private:
  using RawWriter = qos::Writer<qos::RawMessage, qos::RawCdrPubSubType>;
  RawWriter& writer(const std::string& topic, const char* type);

  eprosima::fastdds::dds::DomainParticipant* participant_;
  qos::Traffic& traffic_;
  eprosima::fastdds::dds::Publisher* publisher_ = nullptr;
  std::map<std::string, std::unique_ptr<RawWriter>> writers_;  // by ROS 2 topic name
  qos::RawMessage message_;
};

}  // namespace colrio::server
