#pragma once
// ROS 1 bags, format 2.0: the index (connections and chunk infos at index_pos) drives the reading;
// chunks stored uncompressed, bz2 or lz4 (the roslz4 frame format). A bag without an index (a
// recording that was not closed) is refused with a message saying to run `rosbag reindex`.
// Message types are reported in ROS 2 spelling (sensor_msgs/Imu -> sensor_msgs/msg/Imu).
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "colrio/bag/bag_reader.hpp"

namespace colrio::bag {

std::unique_ptr<BagReader> open_ros1_bag(const std::filesystem::path& path);

/// The ROS 2 spelling of a ROS 1 message type: "pkg/Type" -> "pkg/msg/Type". nullopt for a name
/// that is not "pkg/Type" (empty parts, no slash or more than one).
std::optional<std::string> ros2_type_name(const std::string& ros1_type);

}  // namespace colrio::bag
