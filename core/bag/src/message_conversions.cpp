// From decoded messages to what the estimator reads: a PointCloud2 as an io::LidarFrame (through
// the layout of its fields), an Imu as an io::ImuSample, and a LinkTrack message as a RangeFrame.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <initializer_list>
#include <limits>
#include <stdexcept>
#include <string>

#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/messages.hpp"

namespace colrio::bag {
namespace {

// sensor_msgs/PointField datatype constants.
enum Datatype : std::uint8_t {
  kInt8 = 1, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64
};

// No LiDAR integrates one frame for this long; a longer span means the times are not in the unit
// their datatype implies (Livox writes float64 nanoseconds, for one).
constexpr double kMaxSweepSpanS = 10.0;

std::size_t datatype_size(std::uint8_t type) {
  switch (type) {
    case kInt8: case kUint8: return 1;
    case kInt16: case kUint16: return 2;
    case kInt32: case kUint32: case kFloat32: return 4;
    case kFloat64: return 8;
    default: return 0;
  }
}

template <class T>
double load(const std::uint8_t* p) {
  T value;
  std::memcpy(&value, p, sizeof(T));  // little-endian cloud on a little-endian host
  return static_cast<double>(value);
}

// One value of a field whose datatype was checked by the layout.
double read_value(const std::uint8_t* p, std::uint8_t type) {
  switch (type) {
    case kInt8: return load<std::int8_t>(p);
    case kUint8: return load<std::uint8_t>(p);
    case kInt16: return load<std::int16_t>(p);
    case kUint16: return load<std::uint16_t>(p);
    case kInt32: return load<std::int32_t>(p);
    case kUint32: return load<std::uint32_t>(p);
    case kFloat32: return load<float>(p);
    default: return load<double>(p);
  }
}

// Throws unless one value of `type` at `offset` lies inside a point.
void require_in_point(const PointCloud2& cloud, const std::string& name, std::uint32_t offset,
                      std::uint8_t type) {
  const std::size_t size = datatype_size(type);
  if (size == 0) {
    throw MessageError("PointCloud2 field '" + name + "' has unknown datatype " +
                       std::to_string(type));
  }
  if (std::uint64_t{offset} + size > cloud.point_step) {
    throw MessageError("PointCloud2 field '" + name + "' at offset " + std::to_string(offset) +
                       " lies outside point_step " + std::to_string(cloud.point_step));
  }
}

// The first field with one of `names`, checked to be one value inside the point.
std::optional<PointField> find_channel(const PointCloud2& cloud,
                                       std::initializer_list<const char*> names) {
  for (const char* name : names) {
    for (const PointField& field : cloud.fields) {
      if (field.name != name) continue;
      if (field.count != 1) {
        throw MessageError("PointCloud2 field '" + field.name + "' has count " +
                           std::to_string(field.count) + ", expected 1");
      }
      require_in_point(cloud, field.name, field.offset, field.datatype);
      return field;
    }
  }
  return std::nullopt;
}

PointField require_coordinate(const PointCloud2& cloud, const char* name) {
  const std::optional<PointField> field = find_channel(cloud, {name});
  if (!field) throw MessageError(std::string("PointCloud2 has no '") + name + "' field");
  if (field->datatype != kFloat32 && field->datatype != kFloat64) {
    throw MessageError(std::string("PointCloud2 field '") + name + "' has datatype " +
                       std::to_string(field->datatype) + ", expected FLOAT32 (7) or FLOAT64 (8)");
  }
  return *field;
}

// Calls visit(point) for each point's first byte, row by row (rows start at row_step multiples).
template <class Visit>
void for_each_point(const PointCloud2& cloud, Visit visit) {
  for (std::size_t row = 0; row < cloud.height; ++row) {
    const std::uint8_t* p = cloud.data.data() + row * cloud.row_step;
    for (std::size_t col = 0; col < cloud.width; ++col, p += cloud.point_step) visit(p);
  }
}

// Non-finite coordinates mark missing returns in organised clouds; so does the origin.
bool read_xyz(const std::uint8_t* p, const CloudLayout& layout, Eigen::Vector3d& xyz) {
  xyz = {read_value(p + layout.x, layout.xyz_type), read_value(p + layout.y, layout.xyz_type),
         read_value(p + layout.z, layout.xyz_type)};
  return xyz.allFinite() && !xyz.isZero(0.0);
}

// FLOAT64 times are absolute or sweep-relative seconds, depending on the driver: decided by
// whether the first kept point's time lies closer to the header stamp or to zero.
PointTime float64_time_kind(const PointCloud2& cloud, const CloudLayout& layout) {
  const double header_s = static_cast<double>(cloud.header.stamp_ns) * 1e-9;
  std::optional<double> first;
  for_each_point(cloud, [&](const std::uint8_t* p) {
    Eigen::Vector3d xyz;
    if (first || !read_xyz(p, layout, xyz)) return;
    const double t = read_value(p + layout.time->offset, kFloat64);
    if (std::isfinite(t)) first = t;
  });
  if (first && std::abs(*first - header_s) < std::abs(*first)) return PointTime::AbsoluteSeconds;
  return PointTime::RelativeSeconds;
}

PointTime time_kind(const PointCloud2& cloud, const CloudLayout& layout) {
  switch (layout.time->datatype) {
    case kFloat32: return PointTime::RelativeSeconds;
    case kUint32: return PointTime::RelativeNanoseconds;
    case kFloat64: return float64_time_kind(cloud, layout);
    default:
      throw MessageError("PointCloud2 time field '" + layout.time->name + "' has datatype " +
                         std::to_string(layout.time->datatype) +
                         ": expected FLOAT32 s, UINT32 ns or FLOAT64 s");
  }
}

// A layout made from another cloud may not fit this one.
void require_layout_fits(const PointCloud2& cloud, const CloudLayout& layout) {
  if (cloud.is_bigendian) throw MessageError("big-endian PointCloud2 is not supported");
  if (layout.xyz_type != kFloat32 && layout.xyz_type != kFloat64) {
    throw MessageError("CloudLayout xyz_type " + std::to_string(layout.xyz_type) +
                       " is not FLOAT32 or FLOAT64");
  }
  require_in_point(cloud, "x", layout.x, layout.xyz_type);
  require_in_point(cloud, "y", layout.y, layout.xyz_type);
  require_in_point(cloud, "z", layout.z, layout.xyz_type);
  for (const auto* field : {&layout.intensity, &layout.ring, &layout.time}) {
    if (*field) require_in_point(cloud, (*field)->name, (*field)->offset, (*field)->datatype);
  }
}

// The values of one kept point's optional channels, checked.
float read_intensity(const std::uint8_t* p, const PointField& field) {
  const double value = read_value(p + field.offset, field.datatype);
  if (!std::isfinite(value)) throw MessageError("PointCloud2 point has a non-finite intensity");
  return static_cast<float>(value);
}

std::uint16_t read_ring(const std::uint8_t* p, const PointField& field) {
  const double value = read_value(p + field.offset, field.datatype);
  if (!(value >= 0.0 && value <= 65535.0)) {  // also refuses NaN
    throw MessageError("PointCloud2 point has ring " + std::to_string(value) +
                       ", outside 0..65535");
  }
  return static_cast<std::uint16_t>(value);
}

double read_time(const std::uint8_t* p, const PointField& field, double scale) {
  const double value = read_value(p + field.offset, field.datatype) * scale;
  if (!std::isfinite(value)) throw MessageError("PointCloud2 point has a non-finite time");
  return value;
}

// Sets stamp, duration and cloud.time from the kept points' times (seconds, relative to the
// header stamp unless `absolute`).
void set_times(io::LidarFrame& frame, const std::vector<double>& times, double header_s,
               bool absolute) {
  const auto [lo, hi] = std::minmax_element(times.begin(), times.end());
  frame.stamp = (absolute ? 0.0 : header_s) + *lo;
  frame.duration = *hi - *lo;
  if (frame.duration > kMaxSweepSpanS) {
    throw MessageError("PointCloud2 point times span " + std::to_string(frame.duration) +
                       " s: not a sweep, or not in the unit the time field's datatype implies");
  }
  frame.cloud.time.resize(times.size());
  for (std::size_t i = 0; i < times.size(); ++i) {
    frame.cloud.time[i] = static_cast<float>(times[i] - *lo);
  }
}

// Throws unless a LinkTrack value is a whole number that fits `max`.
std::uint64_t whole_number(double value, double max, const char* what) {
  if (!(value >= 0.0 && value <= max) || value != std::floor(value)) {
    throw MessageError(std::string("UWB array ") + what + " " + std::to_string(value) +
                       " is not a whole number in 0.." + std::to_string(max));
  }
  return static_cast<std::uint64_t>(value);
}

RangeFrame::Range checked_range(std::uint32_t node, double distance, float fp, float rx) {
  if (!std::isfinite(distance) || distance < 0.0) {
    throw MessageError("UWB range to node " + std::to_string(node) + " has distance " +
                       std::to_string(distance));
  }
  if (!std::isfinite(fp) || !std::isfinite(rx)) {
    throw MessageError("UWB range to node " + std::to_string(node) + " has a non-finite power");
  }
  return {node, distance, fp, rx};
}

// Throws unless the array's layout describes neighbour records inside its data.
void check_uwb_layout(const Float64MultiArray& array) {
  if (array.dims.size() != 2) {
    throw MessageError("UWB array has " + std::to_string(array.dims.size()) +
                       " layout dims, expected 2 (neighbour, field)");
  }
  const Float64MultiArray::Dimension& fields = array.dims[1];
  if (fields.size < 4 || fields.stride < fields.size) {
    throw MessageError("UWB array field dim has size " + std::to_string(fields.size) +
                       " and stride " + std::to_string(fields.stride) +
                       ", expected size >= 4 and stride >= size");
  }
  if (array.data_offset < 3 || array.data_offset > array.data.size()) {
    throw MessageError("UWB array data_offset " + std::to_string(array.data_offset) +
                       " must hold own node id and stamp and lie within the " +
                       std::to_string(array.data.size()) + " values");
  }
  const std::uint32_t neighbours = array.dims[0].size;
  if (neighbours == 0) return;
  // Values of the last neighbour reach index last + 3; uint32 operands: no uint64 overflow.
  const std::uint64_t last =
      std::uint64_t{array.data_offset} + std::uint64_t{fields.stride} * (neighbours - 1) + 3;
  if (last >= array.data.size()) {
    throw MessageError("UWB array layout of " + std::to_string(neighbours) +
                       " neighbours reaches index " + std::to_string(last) + " of " +
                       std::to_string(array.data.size()) + " values");
  }
}

}  // namespace

CloudLayout cloud_layout(const PointCloud2& cloud) {
  check_point_cloud2(cloud);
  if (cloud.is_bigendian) {
    throw MessageError("big-endian PointCloud2 is not supported (no recorder we know writes it)");
  }
  const PointField x = require_coordinate(cloud, "x");
  const PointField y = require_coordinate(cloud, "y");
  const PointField z = require_coordinate(cloud, "z");
  if (y.datatype != x.datatype || z.datatype != x.datatype) {
    throw MessageError("PointCloud2 fields x, y, z have different datatypes");
  }
  CloudLayout layout;
  layout.x = x.offset;
  layout.y = y.offset;
  layout.z = z.offset;
  layout.xyz_type = x.datatype;
  layout.intensity = find_channel(cloud, {"intensity"});
  layout.ring = find_channel(cloud, {"ring", "channel"});
  layout.time = find_channel(cloud, {"time", "t", "timestamp", "time_stamp"});
  if (layout.time) layout.time_kind = time_kind(cloud, layout);
  return layout;
}

io::LidarFrame to_lidar_frame(const PointCloud2& cloud, const CloudLayout& layout,
                              double sweep_period_s) {
  io::LidarFrame frame;
  to_lidar_frame(cloud, layout, sweep_period_s, frame);
  return frame;
}

void to_lidar_frame(const PointCloud2& cloud, const CloudLayout& layout, double sweep_period_s,
                    io::LidarFrame& frame) {
  if (!std::isfinite(sweep_period_s) || sweep_period_s < 0.0) {
    throw std::invalid_argument("to_lidar_frame: sweep_period_s must be finite and >= 0");
  }
  check_point_cloud2(cloud);
  require_layout_fits(cloud, layout);
  const bool timed = layout.time && layout.time_kind != PointTime::Absent;
  const double time_scale = layout.time_kind == PointTime::RelativeNanoseconds ? 1e-9 : 1.0;

  geometry::PointCloud& out = frame.cloud;
  out.clear();
  const std::size_t n = std::size_t{cloud.width} * cloud.height;
  out.reserve(n, layout.intensity.has_value(), timed, layout.ring.has_value());
  thread_local std::vector<double> times;  // double: absolute seconds need it; kept: no page faults a sweep
  times.clear();
  if (timed) times.reserve(n);
  for_each_point(cloud, [&](const std::uint8_t* p) {
    Eigen::Vector3d xyz;
    if (!read_xyz(p, layout, xyz)) return;
    out.xyz.push_back(xyz.cast<float>());
    if (layout.intensity) out.intensity.push_back(read_intensity(p, *layout.intensity));
    if (layout.ring) out.ring.push_back(read_ring(p, *layout.ring));
    if (timed) times.push_back(read_time(p, *layout.time, time_scale));
  });

  const double header_s = static_cast<double>(cloud.header.stamp_ns) * 1e-9;
  if (times.empty()) {
    frame.stamp = header_s;
    frame.duration = sweep_period_s;
    return;
  }
  set_times(frame, times, header_s, layout.time_kind == PointTime::AbsoluteSeconds);
}

io::ImuSample to_imu_sample(const Imu& imu) {
  io::ImuSample sample;
  sample.t = static_cast<double>(imu.header.stamp_ns) * 1e-9;
  sample.gyro = imu.angular_velocity;
  sample.accel = imu.linear_acceleration;
  return sample;
}

RangeFrame range_frame_from_multi_array(const Float64MultiArray& array) {
  check_uwb_layout(array);
  const std::vector<double>& data = array.data;
  constexpr double kMaxU32 = std::numeric_limits<std::uint32_t>::max();
  RangeFrame frame;
  frame.own_node = static_cast<std::uint32_t>(whole_number(data[0], kMaxU32, "own node id"));
  // 9.2e9 s keeps sec * 1e9 + nanosec inside int64.
  const std::uint64_t sec = whole_number(data[1], 9.2e9, "stamp seconds");
  const std::uint64_t nanosec = whole_number(data[2], 999999999.0, "stamp nanoseconds");
  frame.stamp_ns = static_cast<std::int64_t>(sec * 1000000000u + nanosec);

  const std::uint32_t neighbours = array.dims[0].size;
  const std::size_t stride = array.dims[1].stride;
  frame.ranges.reserve(neighbours);  // bounded: check_uwb_layout fitted them in the data
  for (std::size_t i = 0; i < neighbours; ++i) {
    const double* v = data.data() + array.data_offset + stride * i;
    const auto node = static_cast<std::uint32_t>(whole_number(v[0], kMaxU32, "neighbour node id"));
    frame.ranges.push_back(
        checked_range(node, v[1], static_cast<float>(v[2]), static_cast<float>(v[3])));
  }
  return frame;
}

RangeFrame range_frame_from_nodeframe2(const LinktrackNodeframe2& frame, std::int64_t stamp_ns) {
  RangeFrame ranges;
  ranges.stamp_ns = stamp_ns;
  ranges.own_node = frame.id;
  ranges.ranges.reserve(frame.nodes.size());
  for (const LinktrackNodeframe2::Node& node : frame.nodes) {
    ranges.ranges.push_back(checked_range(node.id, node.distance, node.fp_rssi, node.rx_rssi));
  }
  return ranges;
}

}  // namespace colrio::bag
