#pragma once
// A valid keyframe for the test publishers (bad_publisher, impostor): its pose part (x = index,
// identity covariance, a cloud announced) and its cloud (a spiral of points, raw float32).
#include <cmath>
#include <cstdint>

#include <colrio/codec/cloud_codec.hpp>
#include <colrio/msgs/Keyframe.h>
#include <colrio/msgs/convert.hpp>

namespace colrio::test {

inline msgs::Keyframe raw_keyframe(std::uint16_t robot, std::uint32_t session, std::uint32_t index) {
  msgs::Keyframe kf;
  kf.schema_version(msgs::KEYFRAME_SCHEMA_VERSION);
  kf.robot_id(robot);
  kf.session_id(session);
  kf.index(index);
  kf.stamp(index);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation().x() = index;
  kf.odom_T_body(msgs::to_msg(pose));
  kf.prev_T_body(msgs::to_msg(Eigen::Isometry3d::Identity()));
  kf.relative_covariance(msgs::to_msg(Eigen::Matrix<double, 6, 6>::Identity().eval()));
  kf.gravity_body({0.0, 0.0, -1.0});
  kf.cloud_follows(true);
  return kf;
}

inline msgs::KeyframeCloud raw_cloud(std::uint16_t robot, std::uint32_t session, std::uint32_t index, int points) {
  geometry::PointCloud cloud;
  for (int i = 0; i < points; ++i) {
    cloud.xyz.emplace_back(std::cos(0.01f * i) * 10.0f, std::sin(0.01f * i) * 10.0f, 0.001f * i);
    cloud.intensity.push_back(static_cast<float>(i % 256));
  }
  codec::EncodeOptions raw;
  raw.codec = codec::Codec::kRawFloat32;
  msgs::KeyframeCloud kc;
  kc.schema_version(msgs::KEYFRAME_CLOUD_SCHEMA_VERSION);
  kc.robot_id(robot);
  kc.session_id(session);
  kc.index(index);
  kc.cloud(codec::encode_cloud(cloud, raw));
  kc.cloud_codec(static_cast<std::uint8_t>(raw.codec));
  kc.cloud_point_count(static_cast<std::uint32_t>(cloud.size()));
  return kc;
}

}  // namespace colrio::test
