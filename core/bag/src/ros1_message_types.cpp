#include "colrio/bag/ros1_message_types.hpp"

#include <map>
#include <sstream>
#include <stdexcept>

#include "colrio/bag/md5.hpp"

namespace colrio::bag {
namespace {

/// The .msg text of each known type: fields and constants only, one a line.
const std::map<std::string, std::string>& definitions() {
  static const std::map<std::string, std::string> texts = {
      {"std_msgs/Header", "uint32 seq\ntime stamp\nstring frame_id"},
      {"sensor_msgs/PointField",
       "uint8 INT8=1\nuint8 UINT8=2\nuint8 INT16=3\nuint8 UINT16=4\nuint8 INT32=5\nuint8 UINT32=6\n"
       "uint8 FLOAT32=7\nuint8 FLOAT64=8\nstring name\nuint32 offset\nuint8 datatype\nuint32 count"},
      {"sensor_msgs/PointCloud2",
       "Header header\nuint32 height\nuint32 width\nPointField[] fields\nbool is_bigendian\n"
       "uint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense"},
      {"geometry_msgs/Quaternion", "float64 x\nfloat64 y\nfloat64 z\nfloat64 w"},
      {"geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z"},
      {"sensor_msgs/Imu",
       "Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n"
       "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n"
       "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance"},
      {"std_msgs/MultiArrayDimension", "string label\nuint32 size\nuint32 stride"},
      {"std_msgs/MultiArrayLayout", "MultiArrayDimension[] dim\nuint32 data_offset"},
      {"std_msgs/Float64MultiArray", "MultiArrayLayout layout\nfloat64[] data"},
  };
  return texts;
}

bool is_builtin(const std::string& base) {
  static const char* const kBuiltins[] = {"bool",   "byte",   "char",   "int8",    "uint8",   "int16",
                                          "uint16", "int32",  "uint32", "int64",   "uint64",  "float32",
                                          "float64", "string", "time",  "duration"};
  for (const char* b : kBuiltins) {
    if (base == b) return true;
  }
  return false;
}

/// A field's message type in full: "Header" is std_msgs/Header, a bare name is in `package`.
std::string resolve(const std::string& base, const std::string& package) {
  if (base == "Header") return "std_msgs/Header";
  return base.find('/') == std::string::npos ? package + "/" + base : base;
}

const std::string& text_of(const std::string& type) {
  const auto it = definitions().find(type);
  if (it == definitions().end()) throw std::invalid_argument("no ROS 1 definition for message type '" + type + "'");
  return it->second;
}

struct Line {
  std::string type, name;  // name holds "NAME=value" for a constant
  bool constant = false;
};

std::vector<Line> parse(const std::string& text) {
  std::vector<Line> lines;
  std::istringstream in(text);
  for (std::string row; std::getline(in, row);) {
    const auto space = row.find(' ');
    Line line{row.substr(0, space), row.substr(space + 1)};
    line.constant = line.name.find('=') != std::string::npos;
    lines.push_back(line);
  }
  return lines;
}

std::string base_type(const std::string& field_type) { return field_type.substr(0, field_type.find('[')); }
std::string package_of(const std::string& type) { return type.substr(0, type.find('/')); }

std::string md5_of(const std::string& type) {
  // genmsg: constants first, then fields, a nested type replaced by its md5sum, no trailing newline.
  std::string constants, fields;
  for (const Line& line : parse(text_of(type))) {
    const std::string base = base_type(line.type);
    if (line.constant) {
      constants += line.type + " " + line.name + "\n";
    } else if (is_builtin(base)) {
      fields += line.type + " " + line.name + "\n";
    } else {
      fields += md5_of(resolve(base, package_of(type))) + " " + line.name + "\n";
    }
  }
  std::string text = constants + fields;
  if (!text.empty()) text.pop_back();
  return md5_hex(text);
}

/// The nested types of `type`, depth first, each once (the order ROS 1's gendeps lists them).
void dependencies(const std::string& type, std::vector<std::string>& out) {
  for (const Line& line : parse(text_of(type))) {
    const std::string base = base_type(line.type);
    if (line.constant || is_builtin(base)) continue;
    const std::string nested = resolve(base, package_of(type));
    bool seen = false;
    for (const auto& d : out) seen = seen || d == nested;
    if (seen) continue;
    out.push_back(nested);
    dependencies(nested, out);
  }
}

}  // namespace

std::string ros1_type_name(const std::string& type) {
  const auto first = type.find('/');
  if (first == std::string::npos || type.compare(first, 5, "/msg/") != 0) return type;
  return type.substr(0, first) + type.substr(first + 4);
}

Ros1MessageType ros1_message_type(const std::string& type) {
  Ros1MessageType out;
  out.type = ros1_type_name(type);
  out.md5sum = md5_of(out.type);
  out.definition = text_of(out.type) + "\n";
  std::vector<std::string> nested;
  dependencies(out.type, nested);
  for (const auto& d : nested) {
    out.definition += std::string(80, '=') + "\nMSG: " + d + "\n" + text_of(d) + "\n";
  }
  out.definition.pop_back();  // like genpy's full text: no newline after the last line
  return out;
}

}  // namespace colrio::bag
