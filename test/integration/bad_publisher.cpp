// bad_publisher: writes a fixed sequence of good and malformed keyframes for the validation
// integration test. Each line of stdout names what it sent, so a failing test can be read.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <thread>

#include <CLI/CLI.hpp>

#include <colrio/codec/cloud_codec.hpp>
#include <colrio/msgs/KeyframePubSubTypes.h>
#include <colrio/msgs/convert.hpp>
#include <colrio/qos/endpoint.hpp>

namespace fdds = eprosima::fastdds::dds;
using colrio::msgs::Keyframe;

namespace {

Keyframe good_keyframe(std::uint16_t robot, std::uint32_t index) {
  colrio::geometry::PointCloud cloud;
  for (int i = 0; i < 20000; ++i) {
    cloud.xyz.emplace_back(std::cos(0.01f * i) * 10.0f, std::sin(0.01f * i) * 10.0f, 0.001f * i);
    cloud.intensity.push_back(static_cast<float>(i % 256));
  }
  colrio::codec::EncodeOptions raw;
  raw.codec = colrio::codec::Codec::kRawFloat32;
  Keyframe kf;
  kf.schema_version(colrio::msgs::KEYFRAME_SCHEMA_VERSION);
  kf.robot_id(robot);
  kf.session_id(42);
  kf.index(index);
  kf.stamp(index);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation().x() = index;
  kf.odom_T_body(colrio::msgs::to_msg(pose));
  kf.prev_T_body(colrio::msgs::to_msg(Eigen::Isometry3d::Identity()));
  kf.relative_covariance(colrio::msgs::to_msg(Eigen::Matrix<double, 6, 6>::Identity().eval()));
  kf.gravity_body({0.0, 0.0, -1.0});
  kf.cloud(colrio::codec::encode_cloud(cloud, raw));
  kf.cloud_codec(static_cast<std::uint8_t>(raw.codec));
  kf.cloud_point_count(static_cast<std::uint32_t>(cloud.size()));
  return kf;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Publishes good and malformed keyframes (robot 7, and robot 200 beyond --max-robots 64)"};
  int domain = 0;
  app.add_option("-d,--domain", domain, "DDS domain")->required();
  CLI11_PARSE(app, argc, argv);

  colrio::qos::ParticipantConfig config;
  config.name = "bad_publisher";
  config.domain_id = domain;
  auto* participant = colrio::qos::create_participant(config);
  auto* publisher = participant->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
  colrio::qos::Traffic traffic;
  {
    colrio::qos::Writer<Keyframe, colrio::msgs::KeyframePubSubType> robot7(
        participant, publisher, colrio::qos::topic::kKeyframe, colrio::qos::profile::kKeyframeWriter, traffic);
    colrio::qos::Writer<Keyframe, colrio::msgs::KeyframePubSubType> robot200(
        participant, publisher, colrio::qos::topic::kKeyframe, colrio::qos::profile::kKeyframeWriter, traffic);

    // Wait for the server's reader so that nothing is written into the void.
    for (auto* w : {robot7.raw(), robot200.raw()}) {
      fdds::PublicationMatchedStatus matched;
      for (int i = 0; i < 400 && (w->get_publication_matched_status(matched), matched.current_count == 0); ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      if (matched.current_count == 0) {
        std::fprintf(stderr, "bad_publisher: no server matched within 20 s\n");
        return 1;
      }
    }

    auto send = [](auto& writer, Keyframe kf, const char* what) {
      const bool ok = writer.write(kf);
      std::printf("%s robot=%u index=%u written=%d\n", what, kf.robot_id(), kf.index(), ok);
      std::fflush(stdout);
    };

    send(robot7, good_keyframe(7, 0), "good");
    Keyframe nan_pose = good_keyframe(7, 1);
    nan_pose.odom_T_body().position()[1] = std::numeric_limits<double>::quiet_NaN();
    send(robot7, nan_pose, "nan_pose");
    Keyframe short_blob = good_keyframe(7, 2);
    short_blob.cloud().resize(short_blob.cloud().size() / 2);
    send(robot7, short_blob, "short_blob");
    Keyframe unknown_codec = good_keyframe(7, 3);
    unknown_codec.cloud_codec(77);
    send(robot7, unknown_codec, "unknown_codec");
    Keyframe count_mismatch = good_keyframe(7, 4);
    count_mismatch.cloud_point_count(count_mismatch.cloud_point_count() + 100);
    send(robot7, count_mismatch, "count_mismatch");
    send(robot200, good_keyframe(200, 0), "unknown_robot");
    send(robot7, good_keyframe(7, 0), "duplicate");
    send(robot7, good_keyframe(7, 5), "good");
    send(robot7, good_keyframe(7, 3), "out_of_order");
    send(robot7, good_keyframe(7, 6), "good");

    // Keep the writers (and their transient-local history) until the server has everything.
    robot7.raw()->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(30, 0));
    robot200.raw()->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(30, 0));
    std::this_thread::sleep_for(std::chrono::seconds(1));
  }
  colrio::qos::destroy_participant(participant);
  return 0;
}
