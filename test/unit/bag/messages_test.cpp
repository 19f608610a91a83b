// Message decoders and conversions (core/bag/messages.hpp), against the s3e_layout bag's reference
// values (shared/data/rosbag2/s3e_layout/expected.json, written by a third-party CDR serializer)
// and against ROS 1 and big-endian CDR bytes built here by hand, field by field from the .msg
// definitions.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/bag_reader.hpp"
#include "colrio/bag/messages.hpp"
#include "message_equality.hpp"

namespace colrio::bag {
namespace {

using testing::expect_same;

// The returning decoder, as one function object (decode_point_cloud2 also has an in-place overload).
PointCloud2 decode_cloud(Serialization format, const std::uint8_t* data, std::size_t size) {
  return decode_point_cloud2(format, data, size);
}

using nlohmann::json;
using Bytes = std::vector<std::uint8_t>;

const std::string kBagDir = COLRIO_SHARED_DATA "/rosbag2/s3e_layout";

const json& expected() {
  static const json value = [] {
    std::ifstream in(kBagDir + "/expected.json");
    if (!in) throw std::runtime_error("cannot open " + kBagDir + "/expected.json");
    return json::parse(in);
  }();
  return value;
}

struct TopicMessages {
  TopicInfo info;
  std::vector<BagMessage> messages;  // in the topic's order (BagMessage::index)
};

// Every message of the bag (480, 3.5 MB), read once through open_bag.
const std::map<std::string, TopicMessages>& bag() {
  static const std::map<std::string, TopicMessages> topics = [] {
    std::map<std::string, TopicMessages> out;
    const auto reader = open_bag(kBagDir);
    for (const TopicInfo& info : reader->topics()) out[info.name].info = info;
    BagMessage message;
    while (reader->next(message)) {
      TopicMessages& topic = out.at(reader->topics().at(message.topic).name);
      if (message.index != topic.messages.size()) throw std::runtime_error("index out of order");
      topic.messages.push_back(message);
    }
    return out;
  }();
  return topics;
}

std::vector<const json*> expected_topics(const std::string& type) {
  std::vector<const json*> out;
  for (const json& topic : expected().at("topics")) {
    if (topic.at("type").get<std::string>() == type) out.push_back(&topic);
  }
  return out;
}

const Bytes& first_blob(const json& topic) {
  const TopicMessages& messages = bag().at(topic.at("name").get<std::string>());
  if (messages.messages.empty()) throw std::runtime_error("topic has no messages");
  return messages.messages.front().data;
}

const Bytes& first_blob_of(const std::string& type) {
  return first_blob(*expected_topics(type).at(0));
}

std::int64_t stamp_ns(const json& stamp) {
  return stamp.at("sec").get<std::int64_t>() * 1000000000 + stamp.at("nanosec").get<std::int64_t>();
}

// ---- Hand-built message bytes: ROS 1 (packed, little-endian), CDR little- or big-endian.

class Wire {
 public:
  enum Kind { CdrLe, CdrBe, Ros1 };
  explicit Wire(Kind kind) : kind_(kind) {
    if (kind != Ros1) bytes = {0x00, kind == CdrLe ? std::uint8_t{1} : std::uint8_t{0}, 0, 0};
  }
  Serialization format() const { return kind_ == Ros1 ? Serialization::Ros1 : Serialization::Cdr; }
  bool ros1() const { return kind_ == Ros1; }

  template <class T>
  Wire& put(T value) {
    if (kind_ != Ros1) {
      while ((bytes.size() - 4) % sizeof(T) != 0) bytes.push_back(0);
    }
    std::uint8_t raw[sizeof(T)];
    std::memcpy(raw, &value, sizeof(T));
    if (kind_ == CdrBe) std::reverse(raw, raw + sizeof(T));
    bytes.insert(bytes.end(), raw, raw + sizeof(T));
    return *this;
  }
  template <class T, std::size_t N>
  Wire& put_all(const std::array<T, N>& values) {
    for (const T& v : values) put(v);
    return *this;
  }
  Wire& str(const std::string& s) {
    put<std::uint32_t>(static_cast<std::uint32_t>(s.size() + (ros1() ? 0 : 1)));
    bytes.insert(bytes.end(), s.begin(), s.end());
    if (!ros1()) bytes.push_back(0);
    return *this;
  }
  Wire& header(std::int64_t stamp, const std::string& frame, std::uint32_t seq) {
    if (ros1()) put<std::uint32_t>(seq);
    if (ros1()) {
      put<std::uint32_t>(static_cast<std::uint32_t>(stamp / 1000000000));
    } else {
      put<std::int32_t>(static_cast<std::int32_t>(stamp / 1000000000));
    }
    put<std::uint32_t>(static_cast<std::uint32_t>(stamp % 1000000000));
    return str(frame);
  }

  Bytes bytes;

 private:
  Kind kind_;
};

Bytes encode_imu(Wire::Kind kind, const Imu& imu, std::uint32_t seq = 0) {
  Wire w(kind);
  w.header(imu.header.stamp_ns, imu.header.frame_id, seq);
  const Eigen::Quaterniond& q = imu.orientation;
  w.put(q.x()).put(q.y()).put(q.z()).put(q.w()).put_all(imu.orientation_covariance);
  for (int i = 0; i < 3; ++i) w.put(imu.angular_velocity[i]);
  w.put_all(imu.angular_velocity_covariance);
  for (int i = 0; i < 3; ++i) w.put(imu.linear_acceleration[i]);
  w.put_all(imu.linear_acceleration_covariance);
  return w.bytes;
}

Bytes encode_cloud(Wire::Kind kind, const PointCloud2& cloud, std::uint32_t seq = 0) {
  Wire w(kind);
  w.header(cloud.header.stamp_ns, cloud.header.frame_id, seq);
  w.put(cloud.height).put(cloud.width).put(static_cast<std::uint32_t>(cloud.fields.size()));
  for (const PointField& f : cloud.fields) w.str(f.name).put(f.offset).put(f.datatype).put(f.count);
  w.put<std::uint8_t>(cloud.is_bigendian).put(cloud.point_step).put(cloud.row_step);
  w.put(static_cast<std::uint32_t>(cloud.data.size()));
  w.bytes.insert(w.bytes.end(), cloud.data.begin(), cloud.data.end());
  w.put<std::uint8_t>(cloud.is_dense);
  return w.bytes;
}

Bytes encode_nodeframe2(Wire::Kind kind, const LinktrackNodeframe2& f) {
  Wire w(kind);
  w.put(f.role).put(f.id).put(f.local_time).put(f.system_time).put(f.voltage);
  w.put_all(f.pos_3d).put_all(f.eop_3d).put_all(f.vel_3d).put_all(f.angle_3d);
  w.put_all(f.quaternion).put_all(f.imu_gyro_3d).put_all(f.imu_acc_3d);
  w.put(static_cast<std::uint32_t>(f.nodes.size()));
  for (const auto& n : f.nodes) {
    w.put(n.role).put(n.id).put(n.distance).put(n.fp_rssi).put(n.rx_rssi);
  }
  return w.bytes;
}

Bytes encode_nav_sat_fix(Wire::Kind kind, const NavSatFix& fix) {
  Wire w(kind);
  w.header(fix.header.stamp_ns, fix.header.frame_id, 3);
  w.put(fix.status).put(fix.service).put(fix.latitude).put(fix.longitude).put(fix.altitude);
  w.put_all(fix.position_covariance).put(fix.position_covariance_type);
  return w.bytes;
}

// ---- The s3e_layout bag against expected.json.

TEST(MessagesS3eLayout, PointCloud2FirstMessageMatchesExpected) {
  for (const json* topic : expected_topics("sensor_msgs/msg/PointCloud2")) {
    SCOPED_TRACE(topic->at("name").get<std::string>());
    const json& want = topic->at("first_message");
    const Bytes& blob = first_blob(*topic);
    ASSERT_EQ(blob.size(), topic->at("first_blob_bytes").get<std::size_t>());
    const PointCloud2 cloud = decode_point_cloud2(Serialization::Cdr, blob.data(), blob.size());
    EXPECT_EQ(cloud.header.stamp_ns, stamp_ns(want.at("header").at("stamp")));
    EXPECT_EQ(cloud.header.frame_id, want.at("header").at("frame_id").get<std::string>());
    EXPECT_EQ(cloud.height, want.at("height").get<std::uint32_t>());
    EXPECT_EQ(cloud.width, want.at("width").get<std::uint32_t>());
    ASSERT_EQ(cloud.fields.size(), want.at("fields").size());
    for (std::size_t i = 0; i < cloud.fields.size(); ++i) {
      const json& field = want.at("fields")[i];
      EXPECT_EQ(cloud.fields[i].name, field.at("name").get<std::string>());
      EXPECT_EQ(cloud.fields[i].offset, field.at("offset").get<std::uint32_t>());
      EXPECT_EQ(cloud.fields[i].datatype, field.at("datatype").get<std::uint8_t>());
      EXPECT_EQ(cloud.fields[i].count, field.at("count").get<std::uint32_t>());
    }
    EXPECT_EQ(cloud.is_bigendian, want.at("is_bigendian").get<bool>());
    EXPECT_EQ(cloud.point_step, want.at("point_step").get<std::uint32_t>());
    EXPECT_EQ(cloud.row_step, want.at("row_step").get<std::uint32_t>());
    EXPECT_EQ(cloud.data.size(), want.at("data_length").get<std::size_t>());
    EXPECT_EQ(cloud.is_dense, want.at("is_dense").get<bool>());

    const CloudLayout layout = cloud_layout(cloud);
    EXPECT_EQ(layout.x, 0u);
    EXPECT_EQ(layout.y, 4u);
    EXPECT_EQ(layout.z, 8u);
    EXPECT_EQ(layout.xyz_type, 7);
    ASSERT_TRUE(layout.intensity && layout.ring && layout.time);
    EXPECT_EQ(layout.intensity->offset, 12u);
    EXPECT_EQ(layout.ring->offset, 16u);
    EXPECT_EQ(layout.time->offset, 18u);
    EXPECT_EQ(layout.time_kind, PointTime::RelativeSeconds);

    // Every beam hits the ground or the cylinder: no point is dropped, so indices match.
    const io::LidarFrame frame = to_lidar_frame(cloud, layout, 0.1);
    ASSERT_EQ(frame.cloud.size(), std::size_t{cloud.width} * cloud.height);
    ASSERT_TRUE(frame.cloud.consistent() && frame.cloud.has_intensity() &&
                frame.cloud.has_ring() && frame.cloud.has_time());
    float latest = 0.0f;
    for (const char* list : {"first_points", "more_points"}) {
      for (const json& point : want.at(list)) {
        const auto i = point.at("index").get<std::size_t>();
        SCOPED_TRACE("point " + std::to_string(i));
        EXPECT_EQ(frame.cloud.xyz[i].x(), point.at("x").get<float>());
        EXPECT_EQ(frame.cloud.xyz[i].y(), point.at("y").get<float>());
        EXPECT_EQ(frame.cloud.xyz[i].z(), point.at("z").get<float>());
        EXPECT_EQ(frame.cloud.intensity[i], point.at("intensity").get<float>());
        EXPECT_EQ(frame.cloud.ring[i], point.at("ring").get<std::uint16_t>());
        EXPECT_EQ(frame.cloud.time[i], point.at("time").get<float>());  // the earliest is 0
        latest = std::max(latest, point.at("time").get<float>());
      }
    }
    // The first point fires at the header stamp; the listed point 1439 is in the last column.
    EXPECT_EQ(frame.stamp, static_cast<double>(cloud.header.stamp_ns) * 1e-9);
    EXPECT_EQ(frame.duration, static_cast<double>(latest));
  }
}

TEST(MessagesS3eLayout, ImuFirstMessageMatchesExpected) {
  for (const json* topic : expected_topics("sensor_msgs/msg/Imu")) {
    SCOPED_TRACE(topic->at("name").get<std::string>());
    const json& want = topic->at("first_message");
    const Bytes& blob = first_blob(*topic);
    const Imu imu = decode_imu(Serialization::Cdr, blob.data(), blob.size());
    EXPECT_EQ(imu.header.stamp_ns, stamp_ns(want.at("header").at("stamp")));
    EXPECT_EQ(imu.header.frame_id, want.at("header").at("frame_id").get<std::string>());
    const json& q = want.at("orientation");
    EXPECT_EQ(imu.orientation.x(), q.at("x").get<double>());
    EXPECT_EQ(imu.orientation.y(), q.at("y").get<double>());
    EXPECT_EQ(imu.orientation.z(), q.at("z").get<double>());
    EXPECT_EQ(imu.orientation.w(), q.at("w").get<double>());
    const auto vector3 = [](const json& v) {
      return Eigen::Vector3d(v.at("x").get<double>(), v.at("y").get<double>(),
                             v.at("z").get<double>());
    };
    EXPECT_EQ(imu.angular_velocity, vector3(want.at("angular_velocity")));
    EXPECT_EQ(imu.linear_acceleration, vector3(want.at("linear_acceleration")));
    using Cov = std::array<double, 9>;
    EXPECT_EQ(imu.orientation_covariance, want.at("orientation_covariance").get<Cov>());
    EXPECT_EQ(imu.angular_velocity_covariance, want.at("angular_velocity_covariance").get<Cov>());
    EXPECT_EQ(imu.linear_acceleration_covariance,
              want.at("linear_acceleration_covariance").get<Cov>());

    const io::ImuSample sample = to_imu_sample(imu);
    EXPECT_EQ(sample.t, static_cast<double>(imu.header.stamp_ns) * 1e-9);
    EXPECT_EQ(sample.gyro, imu.angular_velocity);
    EXPECT_EQ(sample.accel, imu.linear_acceleration);
  }
}

TEST(MessagesS3eLayout, Float64MultiArrayFirstMessageMatchesExpected) {
  for (const json* topic : expected_topics("std_msgs/msg/Float64MultiArray")) {
    SCOPED_TRACE(topic->at("name").get<std::string>());
    const json& want = topic->at("first_message");
    const Bytes& blob = first_blob(*topic);
    const Float64MultiArray array =
        decode_float64_multi_array(Serialization::Cdr, blob.data(), blob.size());
    const json& dims = want.at("layout").at("dim");
    ASSERT_EQ(array.dims.size(), dims.size());
    for (std::size_t i = 0; i < dims.size(); ++i) {
      EXPECT_EQ(array.dims[i].label, dims[i].at("label").get<std::string>());
      EXPECT_EQ(array.dims[i].size, dims[i].at("size").get<std::uint32_t>());
      EXPECT_EQ(array.dims[i].stride, dims[i].at("stride").get<std::uint32_t>());
    }
    EXPECT_EQ(array.data_offset, want.at("layout").at("data_offset").get<std::uint32_t>());
    EXPECT_EQ(array.data, want.at("data").get<std::vector<double>>());
  }
}

struct Nlos {
  std::string topic;
  std::uint64_t index;
  std::int64_t receive_ns, stamp_ns;
  std::uint32_t own, slot, neighbour;
  double distance;
  float fp, rx;
  bool operator==(const Nlos& o) const {
    return topic == o.topic && index == o.index && receive_ns == o.receive_ns &&
           stamp_ns == o.stamp_ns && own == o.own && slot == o.slot && neighbour == o.neighbour &&
           distance == o.distance && fp == o.fp && rx == o.rx;
  }
};

std::ostream& operator<<(std::ostream& os, const Nlos& n) {
  return os << n.topic << " #" << n.index << " slot " << n.slot << " -> " << n.neighbour << " "
            << n.distance << " m fp " << n.fp << " rx " << n.rx;
}

TEST(MessagesS3eLayout, UwbNlosSamplesAreExactlyTheListedOnes) {
  const json& uwb = expected().at("uwb");
  const auto delay = expected().at("receive_delay_ns").get<std::int64_t>();
  std::vector<Nlos> found;
  std::size_t samples = 0;
  for (const json* topic : expected_topics("std_msgs/msg/Float64MultiArray")) {
    const auto name = topic->at("name").get<std::string>();
    const std::string robot = name.substr(1, name.find('/', 1) - 1);
    const auto own = uwb.at("node_ids").at(robot).get<std::uint32_t>();
    const auto& messages = bag().at(name).messages;
    ASSERT_EQ(messages.size(), topic->at("message_count").get<std::size_t>());
    for (const BagMessage& m : messages) {
      const RangeFrame frame = range_frame_from_multi_array(
          decode_float64_multi_array(Serialization::Cdr, m.data.data(), m.data.size()));
      EXPECT_EQ(frame.own_node, own);
      EXPECT_EQ(frame.stamp_ns, m.receive_time_ns - delay);  // received 1 ms after the stamp
      ASSERT_EQ(frame.ranges.size(), 2u);
      for (std::uint32_t slot = 0; slot < frame.ranges.size(); ++slot) {
        const RangeFrame::Range& r = frame.ranges[slot];
        ASSERT_TRUE(r.fp_rssi && r.rx_rssi);
        EXPECT_NE(r.node, own);
        ++samples;
        const double gap = double{*r.rx_rssi} - double{*r.fp_rssi};
        if (gap > 10.0) {
          found.push_back({name, m.index, m.receive_time_ns, frame.stamp_ns, own, slot, r.node,
                           r.distance, *r.fp_rssi, *r.rx_rssi});
        } else {  // line of sight: the README's gap range (float rounding of the powers aside)
          EXPECT_GE(gap, uwb.at("los_gap_range_dB")[0].get<double>() - 1e-4);
          EXPECT_LE(gap, uwb.at("los_gap_range_dB")[1].get<double>() + 1e-4);
        }
      }
    }
  }
  std::vector<Nlos> want;
  for (const json& s : uwb.at("nlos_samples")) {
    want.push_back({s.at("topic").get<std::string>(), s.at("message_index").get<std::uint64_t>(),
                    s.at("timestamp_ns").get<std::int64_t>(), stamp_ns(s.at("stamp")),
                    s.at("own_node_id").get<std::uint32_t>(),
                    s.at("neighbour_slot").get<std::uint32_t>(),
                    s.at("neighbour_node_id").get<std::uint32_t>(),
                    s.at("distance_m").get<double>(), s.at("fp_rssi_dB").get<float>(),
                    s.at("rx_rssi_dB").get<float>()});
  }
  EXPECT_EQ(samples, uwb.at("samples_total").get<std::size_t>());
  EXPECT_EQ(found, want);
  EXPECT_EQ(found.size(), 3u);
}

// Every prefix of a good blob is refused with MessageError: each is copied to a buffer of exactly
// its length, so a read past the end would touch memory outside it.
template <class Decode>
void expect_every_prefix_throws(const Bytes& blob, Serialization format, Decode decode) {
  for (std::size_t n = 0; n < blob.size(); ++n) {
    const Bytes prefix(blob.begin(), blob.begin() + static_cast<std::ptrdiff_t>(n));
    EXPECT_THROW(decode(format, prefix.data(), prefix.size()), MessageError) << n << " bytes";
  }
}

TEST(MessagesS3eLayout, TruncatedBlobsThrowAtEveryLength) {
  expect_every_prefix_throws(first_blob_of("sensor_msgs/msg/PointCloud2"), Serialization::Cdr,
                             decode_cloud);
  expect_every_prefix_throws(first_blob_of("sensor_msgs/msg/Imu"), Serialization::Cdr, decode_imu);
  expect_every_prefix_throws(first_blob_of("std_msgs/msg/Float64MultiArray"), Serialization::Cdr,
                             decode_float64_multi_array);
}

// A corrupt byte anywhere either decodes to something or throws MessageError; never more.
template <class Decode>
void expect_corruption_contained(Bytes blob, std::size_t from, std::size_t to, Decode decode) {
  for (std::size_t i = from; i < std::min(to, blob.size()); ++i) {
    for (const std::uint8_t value : {std::uint8_t{0x00}, std::uint8_t{0x7f}, std::uint8_t{0xff}}) {
      Bytes bad = blob;
      bad[i] = value;
      try {
        decode(Serialization::Cdr, bad.data(), bad.size());
      } catch (const MessageError&) {
      }
    }
  }
}

TEST(MessagesS3eLayout, CorruptBytesThrowMessageErrorOrDecode) {
  const Bytes& cloud = first_blob_of("sensor_msgs/msg/PointCloud2");
  expect_corruption_contained(cloud, 0, 200, decode_cloud);
  expect_corruption_contained(cloud, cloud.size() - 8, cloud.size(), decode_cloud);
  expect_corruption_contained(first_blob_of("sensor_msgs/msg/Imu"), 0, 400, decode_imu);
  expect_corruption_contained(first_blob_of("std_msgs/msg/Float64MultiArray"), 0, 200,
                              decode_float64_multi_array);
  // A count of 2^32 - 1 fields is refused before anything is allocated.
  Bytes bad = cloud;
  const std::size_t fields_count = 4 + 4 + 4 + 4 + 12 + 4 + 4;  // encapsulation .. width
  ASSERT_EQ(bad[fields_count], 6);
  std::fill_n(bad.begin() + fields_count, 4, 0xff);
  EXPECT_THROW(decode_point_cloud2(Serialization::Cdr, bad.data(), bad.size()), MessageError);
}

TEST(MessagesS3eLayout, TrailingBytesMeanAnotherDefinition) {
  Bytes blob = first_blob_of("sensor_msgs/msg/Imu");
  blob.insert(blob.end(), 3, 0);  // CDR padding to a multiple of 4: accepted
  EXPECT_NO_THROW(decode_imu(Serialization::Cdr, blob.data(), blob.size()));
  blob.push_back(0);
  EXPECT_THROW(decode_imu(Serialization::Cdr, blob.data(), blob.size()), MessageError);
}

// ---- Hand-built bytes: the writer above reproduces the bag's CDR blobs byte for byte, then
// ---- writes the same messages as ROS 1 and big-endian CDR.

TEST(MessagesWire, HandBuiltCdrMatchesTheBagBytes) {
  const Bytes& imu_blob = first_blob_of("sensor_msgs/msg/Imu");
  const Imu imu = decode_imu(Serialization::Cdr, imu_blob.data(), imu_blob.size());
  EXPECT_EQ(encode_imu(Wire::CdrLe, imu), imu_blob);
  const Bytes& cloud_blob = first_blob_of("sensor_msgs/msg/PointCloud2");
  const PointCloud2 cloud =
      decode_point_cloud2(Serialization::Cdr, cloud_blob.data(), cloud_blob.size());
  EXPECT_EQ(encode_cloud(Wire::CdrLe, cloud), cloud_blob);
}

TEST(MessagesWire, BigEndianCdrImuDecodesTheSameValues) {
  const Bytes& blob = first_blob_of("sensor_msgs/msg/Imu");
  const Imu imu = decode_imu(Serialization::Cdr, blob.data(), blob.size());
  Imu other = imu;  // values whose bytes are not palindromes
  other.angular_velocity.z() = 0.03 * 7;
  other.header.stamp_ns += 123456789;
  for (const Imu& want : {imu, other}) {
    const Bytes be = encode_imu(Wire::CdrBe, want);
    ASSERT_EQ(be[1], 0x00);
    ASSERT_EQ(be.size(), blob.size());
    expect_same(decode_imu(Serialization::Cdr, be.data(), be.size()), want);
  }
}

TEST(MessagesWire, Ros1ImuWithSeqDecodes) {
  const Bytes& blob = first_blob_of("sensor_msgs/msg/Imu");
  Imu want = decode_imu(Serialization::Cdr, blob.data(), blob.size());
  want.header.stamp_ns = 1700000123LL * 1000000000 + 456789012;
  want.angular_velocity_covariance[4] = 0.25;
  const Bytes ros1 = encode_imu(Wire::Ros1, want, 4242);
  // Packed: seq, sec, nsec, string, then 37 float64 (4 + 3 * 9 + 2 * 3).
  ASSERT_EQ(ros1.size(), 12 + 4 + want.header.frame_id.size() + 37 * 8);
  expect_same(decode_imu(Serialization::Ros1, ros1.data(), ros1.size()), want);
  expect_every_prefix_throws(ros1, Serialization::Ros1, decode_imu);
  Bytes longer = ros1;
  longer.push_back(0);  // ROS 1 has no padding: one spare byte is a different definition
  EXPECT_THROW(decode_imu(Serialization::Ros1, longer.data(), longer.size()), MessageError);
}

TEST(MessagesWire, Ros1PointCloud2WithSeqDecodes) {
  const Bytes& blob = first_blob_of("sensor_msgs/msg/PointCloud2");
  const PointCloud2 want = decode_point_cloud2(Serialization::Cdr, blob.data(), blob.size());
  const Bytes ros1 = encode_cloud(Wire::Ros1, want, 17);
  const PointCloud2 got = decode_point_cloud2(Serialization::Ros1, ros1.data(), ros1.size());
  expect_same(got, want);
  const io::LidarFrame a = to_lidar_frame(got, cloud_layout(got), 0.1);
  const io::LidarFrame b = to_lidar_frame(want, cloud_layout(want), 0.1);
  EXPECT_EQ(a.cloud.xyz, b.cloud.xyz);
  EXPECT_EQ(a.cloud.time, b.cloud.time);
  Bytes head(ros1.begin(), ros1.begin() + 200);  // prefixes through the fields and steps
  expect_every_prefix_throws(head, Serialization::Ros1, decode_cloud);
}

TEST(MessagesWire, Ros1StampIsUnsignedAndNanosecondsAreChecked) {
  Imu imu;
  imu.header.stamp_ns = 3000000000LL * 1000000000;  // past int32 seconds: ROS 1 time is uint32
  Bytes bytes = encode_imu(Wire::Ros1, imu);
  EXPECT_EQ(decode_imu(Serialization::Ros1, bytes.data(), bytes.size()).header.stamp_ns,
            imu.header.stamp_ns);
  const std::uint32_t bad_nsec = 1000000000;
  std::memcpy(bytes.data() + 8, &bad_nsec, 4);
  EXPECT_THROW(decode_imu(Serialization::Ros1, bytes.data(), bytes.size()), MessageError);
}

TEST(MessagesWire, NonFiniteImuValuesThrow) {
  const Bytes& blob = first_blob_of("sensor_msgs/msg/Imu");
  const Imu good = decode_imu(Serialization::Cdr, blob.data(), blob.size());
  for (const double bad : {std::nan(""), std::numeric_limits<double>::infinity()}) {
    for (int which = 0; which < 4; ++which) {
      Imu imu = good;
      if (which == 0) imu.orientation.w() = bad;
      if (which == 1) imu.angular_velocity.y() = bad;
      if (which == 2) imu.linear_acceleration.z() = bad;
      if (which == 3) imu.linear_acceleration_covariance[8] = bad;
      const Bytes bytes = encode_imu(Wire::CdrLe, imu);
      EXPECT_THROW(decode_imu(Serialization::Cdr, bytes.data(), bytes.size()), MessageError);
    }
  }
}

LinktrackNodeframe2 sample_nodeframe2() {
  LinktrackNodeframe2 f;
  f.role = 2;
  f.id = 5;
  f.local_time = 123456;
  f.system_time = 987654321;
  f.voltage = 4.25f;
  f.pos_3d = {1.5f, -2.0f, 0.25f};
  f.eop_3d = {0.1f, 0.2f, 0.3f};
  f.vel_3d = {-0.5f, 0.5f, 0.0f};
  f.angle_3d = {10.0f, 20.0f, 30.0f};
  f.quaternion = {0.0f, 0.0f, 0.70710677f, 0.70710677f};
  f.imu_gyro_3d = {0.01f, 0.02f, 0.03f};
  f.imu_acc_3d = {0.0f, 0.0f, 9.81f};
  f.nodes = {{1, 3, 6.5f, -82.0f, -79.5f}, {1, 9, 12.25f, -95.0f, -80.0f}};
  return f;
}

TEST(MessagesWire, LinktrackNodeframe2DecodesAndGivesRanges) {
  const LinktrackNodeframe2 want = sample_nodeframe2();
  for (const Wire::Kind kind : {Wire::CdrLe, Wire::CdrBe, Wire::Ros1}) {
    const Bytes bytes = encode_nodeframe2(kind, want);
    const Serialization format = kind == Wire::Ros1 ? Serialization::Ros1 : Serialization::Cdr;
    const LinktrackNodeframe2 got = decode_linktrack_nodeframe2(format, bytes.data(), bytes.size());
    EXPECT_EQ(got.role, want.role);
    EXPECT_EQ(got.id, want.id);
    EXPECT_EQ(got.local_time, want.local_time);
    EXPECT_EQ(got.system_time, want.system_time);
    EXPECT_EQ(got.voltage, want.voltage);
    EXPECT_EQ(got.pos_3d, want.pos_3d);
    EXPECT_EQ(got.eop_3d, want.eop_3d);
    EXPECT_EQ(got.vel_3d, want.vel_3d);
    EXPECT_EQ(got.angle_3d, want.angle_3d);
    EXPECT_EQ(got.quaternion, want.quaternion);
    EXPECT_EQ(got.imu_gyro_3d, want.imu_gyro_3d);
    EXPECT_EQ(got.imu_acc_3d, want.imu_acc_3d);
    ASSERT_EQ(got.nodes.size(), 2u);
    const RangeFrame frame = range_frame_from_nodeframe2(got, 77);
    EXPECT_EQ(frame.stamp_ns, 77);
    EXPECT_EQ(frame.own_node, 5u);
    ASSERT_EQ(frame.ranges.size(), 2u);
    for (std::size_t i = 0; i < 2; ++i) {
      EXPECT_EQ(got.nodes[i].role, want.nodes[i].role);
      EXPECT_EQ(frame.ranges[i].node, want.nodes[i].id);
      EXPECT_EQ(frame.ranges[i].distance, double{want.nodes[i].distance});
      EXPECT_EQ(frame.ranges[i].fp_rssi, want.nodes[i].fp_rssi);
      EXPECT_EQ(frame.ranges[i].rx_rssi, want.nodes[i].rx_rssi);
    }
    expect_every_prefix_throws(bytes, format, decode_linktrack_nodeframe2);
  }
  // The fork that inserts `time stamp` after id: 8 extra bytes, refused rather than misread.
  Bytes fork = encode_nodeframe2(Wire::Ros1, want);
  fork.insert(fork.begin() + 2, 8, 0);
  EXPECT_THROW(decode_linktrack_nodeframe2(Serialization::Ros1, fork.data(), fork.size()),
               MessageError);
  LinktrackNodeframe2 bad = want;
  bad.nodes[1].distance = std::nanf("");
  EXPECT_THROW(range_frame_from_nodeframe2(bad, 0), MessageError);
}

TEST(MessagesWire, NavSatFixDecodes) {
  NavSatFix want;
  want.header = {1700000000LL * 1000000000 + 5, "gps"};
  want.status = -1;  // STATUS_NO_FIX
  want.service = 1;
  want.latitude = 31.0256;
  want.longitude = 121.4365;
  want.altitude = std::nan("");  // legal: no altitude
  want.position_covariance = {1, 0, 0, 0, 1, 0, 0, 0, 4};
  want.position_covariance_type = 2;
  for (const Wire::Kind kind : {Wire::CdrLe, Wire::CdrBe, Wire::Ros1}) {
    const Bytes bytes = encode_nav_sat_fix(kind, want);
    const Serialization format = kind == Wire::Ros1 ? Serialization::Ros1 : Serialization::Cdr;
    const NavSatFix got = decode_nav_sat_fix(format, bytes.data(), bytes.size());
    EXPECT_EQ(got.header.stamp_ns, want.header.stamp_ns);
    EXPECT_EQ(got.header.frame_id, "gps");
    EXPECT_EQ(got.status, -1);
    EXPECT_EQ(got.service, 1);
    EXPECT_EQ(got.latitude, want.latitude);
    EXPECT_EQ(got.longitude, want.longitude);
    EXPECT_TRUE(std::isnan(got.altitude));
    EXPECT_EQ(got.position_covariance, want.position_covariance);
    EXPECT_EQ(got.position_covariance_type, 2);
    expect_every_prefix_throws(bytes, format, decode_nav_sat_fix);
  }
}

// ---- Synthetic clouds for the layout and the conversion.

constexpr std::uint8_t kU8 = 2, kU16 = 4, kI32 = 5, kU32 = 6, kF32 = 7, kF64 = 8;

struct CloudBuilder {
  PointCloud2 cloud;
  CloudBuilder(std::vector<PointField> fields, std::uint32_t point_step, std::uint32_t width,
               std::uint32_t height = 1, std::uint32_t row_padding = 0) {
    cloud.header.stamp_ns = 1700000000LL * 1000000000 + 500000000;
    cloud.fields = std::move(fields);
    cloud.point_step = point_step;
    cloud.width = width;
    cloud.height = height;
    cloud.row_step = width * point_step + row_padding;
    cloud.data.assign(std::size_t{cloud.row_step} * height, 0);
  }
  template <class T>
  CloudBuilder& set(std::size_t point, std::uint32_t offset, T value) {
    const std::size_t row = point / cloud.width, col = point % cloud.width;
    std::memcpy(cloud.data.data() + row * cloud.row_step + col * cloud.point_step + offset, &value,
                sizeof(T));
    return *this;
  }
  template <class T>
  CloudBuilder& xyz(std::size_t point, T x, T y, T z) {
    return set(point, 0, x).set(point, sizeof(T), y).set(point, 2 * sizeof(T), z);
  }
};

std::vector<PointField> xyz_fields(std::uint8_t type = kF32) {
  const std::uint32_t s = type == kF64 ? 8 : 4;
  return {{"x", 0, type, 1}, {"y", s, type, 1}, {"z", 2 * s, type, 1}};
}

std::vector<PointField> with(std::vector<PointField> fields, const PointField& more) {
  fields.push_back(more);
  return fields;
}

double header_s(const PointCloud2& cloud) {
  return static_cast<double>(cloud.header.stamp_ns) * 1e-9;
}

TEST(MessagesCloudLayout, RefusesCloudsItCannotRead) {
  const auto refused = [](const PointCloud2& cloud) {
    EXPECT_THROW(cloud_layout(cloud), MessageError);
  };
  refused(CloudBuilder({{"x", 0, kF32, 1}, {"y", 4, kF32, 1}}, 12, 3).cloud);  // no z
  refused(CloudBuilder(xyz_fields(kI32), 12, 3).cloud);                         // integer xyz
  refused(CloudBuilder({{"x", 0, kF32, 1}, {"y", 4, kF32, 1}, {"z", 8, kF64, 1}}, 16, 3).cloud);
  refused(CloudBuilder(xyz_fields(), 8, 3).cloud);                           // z past point_step
  refused(CloudBuilder(with(xyz_fields(), {"intensity", 12, kF32, 1}), 14, 3).cloud);
  refused(CloudBuilder(with(xyz_fields(), {"ring", 12, 9, 1}), 16, 3).cloud);  // datatype 9
  refused(CloudBuilder(with(xyz_fields(), {"time", 12, kF32, 2}), 20, 3).cloud);   // count 2
  refused(CloudBuilder(with(xyz_fields(), {"time", 12, kI32, 1}), 16, 3).cloud);   // int32 time
  PointCloud2 x_count_zero = CloudBuilder(xyz_fields(), 12, 3).cloud;
  x_count_zero.fields[0].count = 0;
  refused(x_count_zero);
  PointCloud2 offset_overflow = CloudBuilder(xyz_fields(), 12, 3).cloud;
  offset_overflow.fields[2].offset = 0xfffffffe;  // offset + 4 wraps in 32 bits
  refused(offset_overflow);
  PointCloud2 big_endian = CloudBuilder(xyz_fields(), 12, 3).cloud;
  big_endian.is_bigendian = true;
  refused(big_endian);
}

TEST(MessagesCloudLayout, RefusesDataShorterThanItsRows) {
  PointCloud2 short_data = CloudBuilder(xyz_fields(), 12, 4, 3).cloud;
  short_data.data.pop_back();  // 143 bytes for 3 rows of 48
  EXPECT_THROW(cloud_layout(short_data), MessageError);
  EXPECT_THROW(to_lidar_frame(short_data, CloudLayout{}, 0.1), MessageError);
  PointCloud2 short_rows = CloudBuilder(xyz_fields(), 12, 4, 3).cloud;
  short_rows.row_step = 47;  // narrower than 4 points of 12 bytes
  EXPECT_THROW(cloud_layout(short_rows), MessageError);
  PointCloud2 huge = CloudBuilder(xyz_fields(), 12, 4, 3).cloud;
  huge.height = 0xffffffff;  // height * row_step overflows 32 bits: still refused
  huge.row_step = 0xffffffff;
  EXPECT_THROW(cloud_layout(huge), MessageError);
  // Through the decoder too.
  const Bytes bytes = encode_cloud(Wire::CdrLe, short_data);
  EXPECT_THROW(decode_point_cloud2(Serialization::Cdr, bytes.data(), bytes.size()), MessageError);
}

TEST(MessagesCloudLayout, FindsOptionalChannelsByName) {
  auto fields = xyz_fields();
  fields.push_back({"i", 12, kF32, 1});  // not "intensity": left out
  fields.push_back({"channel", 16, kU8, 1});
  const CloudLayout layout = cloud_layout(CloudBuilder(fields, 17, 2).cloud);
  EXPECT_FALSE(layout.intensity);
  ASSERT_TRUE(layout.ring);
  EXPECT_EQ(layout.ring->offset, 16u);
  EXPECT_FALSE(layout.time);
  EXPECT_EQ(layout.time_kind, PointTime::Absent);
}

TEST(MessagesLidarFrame, Uint32NanosecondTimesAreRelativeToTheEarliestPoint) {
  // Ouster-like: x y z pad, t uint32 ns at 16, ring uint16 at 20, point_step 24.
  auto fields = xyz_fields();
  fields.push_back({"t", 16, kU32, 1});
  fields.push_back({"ring", 20, kU16, 1});
  CloudBuilder b(fields, 24, 3);
  b.xyz(0, 1.0f, 2.0f, 3.0f).set(0, 16, std::uint32_t{2000000}).set(0, 20, std::uint16_t{7});
  b.xyz(1, 4.0f, 5.0f, 6.0f).set(1, 16, std::uint32_t{500000}).set(1, 20, std::uint16_t{8});
  b.xyz(2, 7.0f, 8.0f, 9.0f).set(2, 16, std::uint32_t{50500000}).set(2, 20, std::uint16_t{9});
  const CloudLayout layout = cloud_layout(b.cloud);
  EXPECT_EQ(layout.time_kind, PointTime::RelativeNanoseconds);
  const io::LidarFrame frame = to_lidar_frame(b.cloud, layout, 0.1);
  ASSERT_EQ(frame.cloud.size(), 3u);
  EXPECT_DOUBLE_EQ(frame.stamp, header_s(b.cloud) + 0.0005);
  EXPECT_DOUBLE_EQ(frame.duration, 0.05);
  EXPECT_FLOAT_EQ(frame.cloud.time[0], 0.0015f);
  EXPECT_EQ(frame.cloud.time[1], 0.0f);
  EXPECT_FLOAT_EQ(frame.cloud.time[2], 0.05f);
  EXPECT_EQ(frame.cloud.ring, (std::vector<std::uint16_t>{7, 8, 9}));
  EXPECT_FALSE(frame.cloud.has_intensity());
  EXPECT_EQ(frame.cloud.xyz[2], Eigen::Vector3f(7, 8, 9));
}

TEST(MessagesLidarFrame, Float64TimesCloseToTheStampAreAbsolute) {
  // Hesai-like: float64 xyz, "timestamp" float64 seconds since the epoch.
  auto fields = with(xyz_fields(kF64), {"timestamp", 24, kF64, 1});
  fields.push_back({"intensity", 32, kU8, 1});
  CloudBuilder b(fields, 33, 2);
  const double t0 = header_s(b.cloud) - 0.1;  // the header is stamped at the sweep's end
  b.xyz(0, 1.0, 0.0, 0.0).set(0, 24, t0 + 0.06).set(0, 32, std::uint8_t{200});
  b.xyz(1, 0.0, 1.0, 0.0).set(1, 24, t0).set(1, 32, std::uint8_t{3});
  const CloudLayout layout = cloud_layout(b.cloud);
  EXPECT_EQ(layout.xyz_type, kF64);
  EXPECT_EQ(layout.time_kind, PointTime::AbsoluteSeconds);
  const io::LidarFrame frame = to_lidar_frame(b.cloud, layout, 0.1);
  EXPECT_EQ(frame.stamp, t0);
  EXPECT_NEAR(frame.duration, 0.06, 1e-6);  // absolute seconds: 2.4e-7 s resolution
  EXPECT_NEAR(frame.cloud.time[0], 0.06f, 1e-6f);
  EXPECT_EQ(frame.cloud.time[1], 0.0f);
  EXPECT_EQ(frame.cloud.intensity, (std::vector<float>{200.0f, 3.0f}));
}

TEST(MessagesLidarFrame, SmallFloat64TimesAreRelative) {
  CloudBuilder b(with(xyz_fields(), {"time_stamp", 12, kF64, 1}), 20, 2);
  b.xyz(0, 1.0f, 1.0f, 1.0f).set(0, 12, 0.025);
  b.xyz(1, 2.0f, 2.0f, 2.0f).set(1, 12, 0.075);
  const CloudLayout layout = cloud_layout(b.cloud);
  EXPECT_EQ(layout.time_kind, PointTime::RelativeSeconds);
  const io::LidarFrame frame = to_lidar_frame(b.cloud, layout, 0.1);
  EXPECT_DOUBLE_EQ(frame.stamp, header_s(b.cloud) + 0.025);
  EXPECT_DOUBLE_EQ(frame.duration, 0.05);
  EXPECT_FLOAT_EQ(frame.cloud.time[1], 0.05f);
}

TEST(MessagesLidarFrame, NegativeFloat32TimesPutTheStampBeforeTheHeader) {
  // ROS 1 velodyne_pointcloud stamps the header at the last packet: times up to 0 from below.
  CloudBuilder b(with(xyz_fields(), {"time", 12, kF32, 1}), 16, 2);
  b.xyz(0, 1.0f, 0.0f, 0.0f).set(0, 12, -0.1f);
  b.xyz(1, 2.0f, 0.0f, 0.0f).set(1, 12, 0.0f);
  const io::LidarFrame frame = to_lidar_frame(b.cloud, cloud_layout(b.cloud), 0.1);
  EXPECT_DOUBLE_EQ(frame.stamp, header_s(b.cloud) - double{0.1f});
  EXPECT_DOUBLE_EQ(frame.duration, double{0.1f});
  EXPECT_EQ(frame.cloud.time, (std::vector<float>{0.0f, 0.1f}));
}

TEST(MessagesLidarFrame, AbsentTimesUseTheHeaderStampAndSweepPeriod) {
  CloudBuilder b(xyz_fields(), 12, 2);
  b.xyz(0, 1.0f, 2.0f, 3.0f).xyz(1, 3.0f, 2.0f, 1.0f);
  const CloudLayout layout = cloud_layout(b.cloud);
  EXPECT_EQ(layout.time_kind, PointTime::Absent);
  const io::LidarFrame frame = to_lidar_frame(b.cloud, layout, 0.1);
  EXPECT_EQ(frame.stamp, header_s(b.cloud));
  EXPECT_EQ(frame.duration, 0.1);
  EXPECT_EQ(frame.cloud.size(), 2u);
  EXPECT_FALSE(frame.cloud.has_time() || frame.cloud.has_ring() || frame.cloud.has_intensity());
  EXPECT_THROW(to_lidar_frame(b.cloud, layout, -0.1), std::invalid_argument);
  EXPECT_THROW(to_lidar_frame(b.cloud, layout, std::nan("")), std::invalid_argument);
}

TEST(MessagesLidarFrame, DropsNonFiniteAndOriginPointsAcrossPaddedRows) {
  // Two rows of three points, 20-byte points (x y z intensity + 4 spare), 8 spare bytes per row.
  auto fields = with(xyz_fields(), {"intensity", 12, kF32, 1});
  fields.push_back({"time", 16, kF32, 1});
  CloudBuilder b(fields, 20, 3, 2, 8);
  const float nan = std::nanf(""), inf = std::numeric_limits<float>::infinity();
  const float xs[6] = {1, nan, 3, 0, 5, inf};
  for (std::size_t i = 0; i < 6; ++i) {
    const float x = xs[i];
    b.xyz(i, x, i == 3 ? 0.0f : 1.0f, i == 3 ? 0.0f : 2.0f)
        .set(i, 12, 10.0f * static_cast<float>(i))
        .set(i, 16, 0.01f * static_cast<float>(i + 1));
  }
  ASSERT_EQ(b.cloud.data.size(), 2u * 68u);
  const io::LidarFrame frame = to_lidar_frame(b.cloud, cloud_layout(b.cloud), 0.1);
  ASSERT_EQ(frame.cloud.size(), 3u);  // points 0, 2 and 4 (4 is in the second row)
  EXPECT_EQ(frame.cloud.xyz[0], Eigen::Vector3f(1, 1, 2));
  EXPECT_EQ(frame.cloud.xyz[1], Eigen::Vector3f(3, 1, 2));
  EXPECT_EQ(frame.cloud.xyz[2], Eigen::Vector3f(5, 1, 2));
  EXPECT_EQ(frame.cloud.intensity, (std::vector<float>{0.0f, 20.0f, 40.0f}));
  EXPECT_DOUBLE_EQ(frame.stamp, header_s(b.cloud) + double{0.01f});
  EXPECT_FLOAT_EQ(frame.cloud.time[2], 0.04f);
  EXPECT_TRUE(frame.cloud.consistent());
}

TEST(MessagesLidarFrame, EveryPointDroppedGivesAnEmptySweepOfOnePeriod) {
  CloudBuilder b(with(xyz_fields(), {"time", 12, kF32, 1}), 16, 2);
  b.xyz(0, std::nanf(""), 0.0f, 0.0f).set(0, 12, 0.05f);  // point 1 stays at the origin
  const io::LidarFrame frame = to_lidar_frame(b.cloud, cloud_layout(b.cloud), 0.1);
  EXPECT_TRUE(frame.cloud.empty());
  EXPECT_EQ(frame.stamp, header_s(b.cloud));
  EXPECT_EQ(frame.duration, 0.1);
}

TEST(MessagesLidarFrame, RefusesBadValuesOfKeptPoints) {
  const auto fields = [] {
    auto f = with(xyz_fields(), {"intensity", 12, kF32, 1});
    f.push_back({"ring", 16, kI32, 1});
    f.push_back({"time", 20, kF32, 1});
    return f;
  }();
  const auto frame_of = [&](auto&& tweak) {
    CloudBuilder b(fields, 24, 2);
    b.xyz(0, 1.0f, 1.0f, 1.0f).xyz(1, 2.0f, 2.0f, 2.0f);
    tweak(b);
    return to_lidar_frame(b.cloud, cloud_layout(b.cloud), 0.1);
  };
  EXPECT_NO_THROW(frame_of([](CloudBuilder&) {}));
  EXPECT_THROW(frame_of([](CloudBuilder& b) { b.set(1, 20, std::nanf("")); }), MessageError);
  EXPECT_THROW(frame_of([](CloudBuilder& b) { b.set(1, 12, std::nanf("")); }), MessageError);
  EXPECT_THROW(frame_of([](CloudBuilder& b) { b.set(1, 16, -1); }), MessageError);
  EXPECT_THROW(frame_of([](CloudBuilder& b) { b.set(1, 16, 70000); }), MessageError);
  EXPECT_THROW(frame_of([](CloudBuilder& b) { b.set(1, 20, 11.0f); }), MessageError);  // 11 s
  // A bad value on a dropped point does not matter.
  EXPECT_NO_THROW(
      frame_of([](CloudBuilder& b) { b.xyz(1, 0.0f, 0.0f, 0.0f).set(1, 20, std::nanf("")); }));
}

TEST(MessagesLidarFrame, RefusesALayoutThatDoesNotFitTheCloud) {
  CloudBuilder wide(with(xyz_fields(), {"time", 12, kF32, 1}), 16, 2);
  CloudBuilder narrow(xyz_fields(), 12, 2);
  const CloudLayout layout = cloud_layout(wide.cloud);
  EXPECT_THROW(to_lidar_frame(narrow.cloud, layout, 0.1), MessageError);
  CloudLayout bad_type = cloud_layout(narrow.cloud);
  bad_type.xyz_type = kU32;
  EXPECT_THROW(to_lidar_frame(narrow.cloud, bad_type, 0.1), MessageError);
}

// ---- UWB arrays: the layout is checked before any index is read.

Float64MultiArray uwb_array() {
  Float64MultiArray a;
  a.dims = {{"node", 2, 8}, {"field", 4, 4}};
  a.data_offset = 5;
  a.data = {3, 1700000000, 250000000, 100, 2000, 1, 5.5, -80, -78, 2, 7.25, -92, -77};
  return a;
}

TEST(MessagesRangeFrame, ReadsThroughTheLayout) {
  const RangeFrame frame = range_frame_from_multi_array(uwb_array());
  EXPECT_EQ(frame.own_node, 3u);
  EXPECT_EQ(frame.stamp_ns, 1700000000250000000);
  ASSERT_EQ(frame.ranges.size(), 2u);
  EXPECT_EQ(frame.ranges[1].node, 2u);
  EXPECT_EQ(frame.ranges[1].distance, 7.25);
  EXPECT_EQ(frame.ranges[1].fp_rssi, -92.0f);
  EXPECT_EQ(frame.ranges[1].rx_rssi, -77.0f);
  // A wider record (stride 6) and a longer preamble (data_offset 6) move every value.
  Float64MultiArray wide = uwb_array();
  wide.dims[1].stride = 6;
  wide.data_offset = 6;
  wide.data = {3, 1700000000, 250000000, 100, 2000, 42, 1, 5.5, -80, -78, 0, 0, 2, 7.25, -92, -77};
  const RangeFrame moved = range_frame_from_multi_array(wide);
  ASSERT_EQ(moved.ranges.size(), 2u);
  EXPECT_EQ(moved.ranges[0].node, 1u);
  EXPECT_EQ(moved.ranges[1].node, 2u);
  EXPECT_EQ(moved.ranges[1].distance, 7.25);
}

TEST(MessagesRangeFrame, RefusesLayoutsAndValuesThatDoNotFit) {
  const auto refused = [](auto&& tweak) {
    Float64MultiArray a = uwb_array();
    tweak(a);
    EXPECT_THROW(range_frame_from_multi_array(a), MessageError);
  };
  refused([](Float64MultiArray& a) { a.dims.pop_back(); });
  refused([](Float64MultiArray& a) { a.dims.push_back({"x", 1, 1}); });
  refused([](Float64MultiArray& a) { a.dims[1].size = 3; });
  refused([](Float64MultiArray& a) { a.dims[1].stride = 3; });
  refused([](Float64MultiArray& a) { a.dims[0].size = 3; });           // third neighbour: no data
  refused([](Float64MultiArray& a) { a.dims[0].size = 0xffffffff; });  // no overflow, no allocation
  refused([](Float64MultiArray& a) { a.dims[1].stride = 0xffffffff; });
  refused([](Float64MultiArray& a) { a.data_offset = 2; });
  refused([](Float64MultiArray& a) { a.data_offset = 14; });
  refused([](Float64MultiArray& a) { a.data_offset = 0xffffffff; });
  refused([](Float64MultiArray& a) { a.data.pop_back(); });
  refused([](Float64MultiArray& a) { a.data[0] = 1.5; });              // own node id
  refused([](Float64MultiArray& a) { a.data[0] = -1; });
  refused([](Float64MultiArray& a) { a.data[2] = 1e9; });              // nanoseconds
  refused([](Float64MultiArray& a) { a.data[1] = std::nan(""); });
  refused([](Float64MultiArray& a) { a.data[9] = 2.5; });              // neighbour node id
  refused([](Float64MultiArray& a) { a.data[10] = std::nan(""); });    // distance
  refused([](Float64MultiArray& a) { a.data[10] = -1.0; });
  refused([](Float64MultiArray& a) { a.data[12] = std::numeric_limits<double>::infinity(); });
  Float64MultiArray none = uwb_array();
  none.dims[0].size = 0;
  EXPECT_TRUE(range_frame_from_multi_array(none).ranges.empty());
}

}  // namespace
}  // namespace colrio::bag
