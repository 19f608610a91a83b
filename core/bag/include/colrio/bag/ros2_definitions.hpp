#pragma once
// The ros2msg definition texts of the ROS 2 types we write, as rosbag2 stores them in an MCAP
// Schema record (encoding "ros2msg") and Foxglove parses them: the type's .msg text, then each
// type it depends on, each once, as a line of 80 '=', "MSG: pkg/Name" and that type's .msg text.
// The texts are ROS 2 Humble's .msg files (common_interfaces 4.2.x, builtin_interfaces 1.2.x)
// with comments dropped: field lines, constants and default values are kept.
#include <string>

namespace colrio::bag {

/// The full definition of `type`, spelt "pkg/msg/Name" (or "pkg/Name"). Known: the types we
/// write (sensor_msgs PointCloud2 and Imu, nav_msgs Odometry and Path, geometry_msgs PoseStamped,
/// visualization_msgs Marker and MarkerArray) and every type they contain. Dependencies come in
/// Humble rosbag2's order (rosbag2_storage_mcap's MessageDefinitionCache): depth first, a type's
/// direct dependencies sorted by name, each written after the first type that names it.
/// Throws std::invalid_argument for another type.
std::string ros2msg_definition(const std::string& type);

}  // namespace colrio::bag
