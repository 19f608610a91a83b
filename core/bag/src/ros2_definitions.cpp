#include "colrio/bag/ros2_definitions.hpp"

#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <unordered_set>

#include "colrio/bag/ros1_message_types.hpp"

namespace colrio::bag {
namespace {

/// Humble's .msg text of each type, keyed "pkg/Name": one field or constant a line, each line
/// ending in a newline as the files do (rosbag2 copies the files, so its sections end in a blank
/// line before the next '=' line; ours too).
const std::map<std::string, std::string>& texts() {
  static const std::map<std::string, std::string> msgs = {
      {"builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n"},
      {"builtin_interfaces/Duration", "int32 sec\nuint32 nanosec\n"},
      {"std_msgs/Header", "builtin_interfaces/Time stamp\nstring frame_id\n"},
      {"std_msgs/ColorRGBA", "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n"},
      {"geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n"},
      {"geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"},
      {"geometry_msgs/Quaternion", "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"},
      {"geometry_msgs/Pose", "Point position\nQuaternion orientation\n"},
      {"geometry_msgs/PoseStamped", "std_msgs/Header header\nPose pose\n"},
      {"geometry_msgs/PoseWithCovariance", "Pose pose\nfloat64[36] covariance\n"},
      {"geometry_msgs/Twist", "Vector3 linear\nVector3 angular\n"},
      {"geometry_msgs/TwistWithCovariance", "Twist twist\nfloat64[36] covariance\n"},
      {"nav_msgs/Odometry",
       "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
       "geometry_msgs/TwistWithCovariance twist\n"},
      {"nav_msgs/Path", "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n"},
      {"sensor_msgs/PointField",
       "uint8 INT8=1\nuint8 UINT8=2\nuint8 INT16=3\nuint8 UINT16=4\nuint8 INT32=5\nuint8 UINT32=6\n"
       "uint8 FLOAT32=7\nuint8 FLOAT64=8\nstring name\nuint32 offset\nuint8 datatype\nuint32 count\n"},
      {"sensor_msgs/PointCloud2",
       "std_msgs/Header header\nuint32 height\nuint32 width\nPointField[] fields\nbool is_bigendian\n"
       "uint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n"},
      {"sensor_msgs/Imu",
       "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n"
       "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n"
       "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n"},
      {"sensor_msgs/CompressedImage", "std_msgs/Header header\nstring format\nuint8[] data\n"},
      {"visualization_msgs/UVCoordinate", "float32 u\nfloat32 v\n"},
      {"visualization_msgs/MeshFile", "string filename\nuint8[] data\n"},
      {"visualization_msgs/Marker",
       "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n"
       "int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n"
       "int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\n"
       "int32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n"
       "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n"
       "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n"
       "builtin_interfaces/Duration lifetime\nbool frame_locked\n"
       "geometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\n"
       "string texture_resource\nsensor_msgs/CompressedImage texture\nUVCoordinate[] uv_coordinates\n"
       "string text\nstring mesh_resource\nMeshFile mesh_file\nbool mesh_use_embedded_materials\n"},
      {"visualization_msgs/MarkerArray", "Marker[] markers\n"},
  };
  return msgs;
}

const std::string& text_of(const std::string& type) {
  const auto it = texts().find(type);
  if (it == texts().end()) throw std::invalid_argument("no ROS 2 definition for message type '" + type + "'");
  return it->second;
}

bool is_primitive(const std::string& type) {
  static const std::unordered_set<std::string> kPrimitives = {
      "bool",  "byte",   "char",  "float32", "float64", "int8",   "uint8",
      "int16", "uint16", "int32", "uint32",  "int64",   "uint64", "string"};
  return kPrimitives.count(type) > 0;
}

/// The message types `type`'s fields name, "pkg/Name", sorted (rosbag2 keeps them in a std::set):
/// each line's first word without its array suffix, a bare name taken to be in `type`'s package.
std::set<std::string> direct_dependencies(const std::string& type) {
  const std::string package = type.substr(0, type.find('/'));
  std::set<std::string> deps;
  std::istringstream in(text_of(type));
  for (std::string line; std::getline(in, line);) {
    const std::string field_type = line.substr(0, line.find_first_of(" ["));
    if (field_type.empty() || is_primitive(field_type)) continue;
    deps.insert(field_type.find('/') == std::string::npos ? package + "/" + field_type : field_type);
  }
  return deps;
}

/// rosbag2's get_full_text: the type's text, then each dependency not yet written, depth first.
std::string append_recursive(const std::string& type, std::set<std::string>& written) {
  std::string result = text_of(type);
  for (const std::string& dep : direct_dependencies(type)) {
    if (!written.insert(dep).second) continue;
    result += "\n" + std::string(80, '=') + "\nMSG: " + dep + "\n" + append_recursive(dep, written);
  }
  return result;
}

}  // namespace

std::string ros2msg_definition(const std::string& type) {
  std::set<std::string> written;
  return append_recursive(ros1_type_name(type), written);  // "pkg/msg/Name" -> "pkg/Name"
}

}  // namespace colrio::bag
