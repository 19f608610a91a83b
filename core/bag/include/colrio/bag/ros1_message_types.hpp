#pragma once
// What a ROS 1 bag's connection record says about a message type: its ROS 1 name, its
// message_definition text (the type's .msg fields, then each type it depends on after a line of
// 80 '=' and "MSG: pkg/Type", as ROS 1 recorders write it; comments left out) and its md5sum,
// computed by ROS 1's rule (genmsg): the MD5 of the type's constants ("type NAME=value") and
// fields ("type name"), a nested message's type replaced by that type's own md5sum.
#include <string>
#include <vector>

namespace colrio::bag {

struct Ros1MessageType {
  std::string type;        ///< "sensor_msgs/PointCloud2"
  std::string md5sum;      ///< 32 hex digits
  std::string definition;  ///< the connection header's message_definition
};

/// The types this module writes, named in either spelling ("sensor_msgs/msg/Imu" or
/// "sensor_msgs/Imu"): sensor_msgs PointCloud2 and Imu, std_msgs Float64MultiArray, and the types
/// they contain (std_msgs/Header, sensor_msgs/PointField, geometry_msgs Quaternion and Vector3,
/// std_msgs MultiArrayLayout and MultiArrayDimension). Throws std::invalid_argument for others.
Ros1MessageType ros1_message_type(const std::string& type);

/// The ROS 1 spelling of a ROS 2 type name: "pkg/msg/Type" -> "pkg/Type" (others unchanged).
std::string ros1_type_name(const std::string& type);

}  // namespace colrio::bag
