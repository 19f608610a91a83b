// bad_publisher: writes a fixed sequence of good and malformed keyframes (pose parts and clouds)
// for the validation integration test. Each line of stdout names what it sent, so a failing test
// can be read.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <thread>

#include <CLI/CLI.hpp>

#include <colrio/msgs/KeyframePubSubTypes.h>
#include <colrio/qos/endpoint.hpp>

#include "raw_keyframe.hpp"

namespace fdds = eprosima::fastdds::dds;
using colrio::msgs::Keyframe;
using colrio::msgs::KeyframeCloud;

namespace {

Keyframe good_keyframe(std::uint16_t robot, std::uint32_t index) { return colrio::test::raw_keyframe(robot, 42, index); }
KeyframeCloud good_cloud(std::uint32_t index) { return colrio::test::raw_cloud(7, 42, index, 20000); }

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
  // Each robot's writer in that robot's partition, as robot_node publishes.
  auto* publisher7 = colrio::qos::create_publisher(participant, colrio::qos::partition::robot(7));
  auto* publisher200 = colrio::qos::create_publisher(participant, colrio::qos::partition::robot(200));
  colrio::qos::Traffic traffic;
  {
    colrio::qos::Writer<Keyframe, colrio::msgs::KeyframePubSubType> robot7(
        participant, publisher7, colrio::qos::topic::kKeyframe, colrio::qos::profile::kKeyframeWriter, traffic);
    colrio::qos::Writer<Keyframe, colrio::msgs::KeyframePubSubType> robot200(
        participant, publisher200, colrio::qos::topic::kKeyframe, colrio::qos::profile::kKeyframeWriter, traffic);
    colrio::qos::Writer<KeyframeCloud, colrio::msgs::KeyframeCloudPubSubType> clouds7(
        participant, publisher7, colrio::qos::topic::kKeyframeCloud, colrio::qos::profile::kKeyframeCloudWriter, traffic);

    // Wait for the server's reader so that nothing is written into the void.
    for (auto* w : {robot7.raw(), robot200.raw(), clouds7.raw()}) {
      fdds::PublicationMatchedStatus matched;
      for (int i = 0; i < 400 && (w->get_publication_matched_status(matched), matched.current_count == 0); ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      if (matched.current_count == 0) {
        std::fprintf(stderr, "bad_publisher: no server matched within 20 s\n");
        return 1;
      }
    }

    auto send = [](auto& writer, auto sample, const char* what) {
      const bool ok = writer.write(sample);
      std::printf("%s robot=%u index=%u written=%d\n", what, sample.robot_id(), sample.index(), ok);
      std::fflush(stdout);
    };

    send(robot7, good_keyframe(7, 0), "good");
    send(robot7, good_keyframe(7, 0), "duplicate");
    Keyframe nan_pose = good_keyframe(7, 1);
    nan_pose.odom_T_body().position()[1] = std::numeric_limits<double>::quiet_NaN();
    send(robot7, nan_pose, "nan_pose");
    for (std::uint32_t i = 2; i <= 4; ++i) send(robot7, good_keyframe(7, i), "good");
    send(robot200, good_keyframe(200, 0), "unknown_robot");
    send(robot7, good_keyframe(7, 5), "good");
    send(robot7, good_keyframe(7, 3), "out_of_order");
    send(robot7, good_keyframe(7, 6), "good");

    send(clouds7, good_cloud(0), "good_cloud");
    send(clouds7, good_cloud(1), "cloud_of_a_refused_keyframe");
    KeyframeCloud short_blob = good_cloud(2);
    short_blob.cloud().resize(short_blob.cloud().size() / 2);
    send(clouds7, short_blob, "short_blob");
    KeyframeCloud unknown_codec = good_cloud(3);
    unknown_codec.cloud_codec(77);
    send(clouds7, unknown_codec, "unknown_codec");
    KeyframeCloud count_mismatch = good_cloud(4);
    count_mismatch.cloud_point_count(count_mismatch.cloud_point_count() + 100);
    send(clouds7, count_mismatch, "count_mismatch");
    send(clouds7, good_cloud(5), "good_cloud");
    send(clouds7, good_cloud(6), "good_cloud");

    // Keep the writers (and their transient-local history) until the server has everything.
    robot7.raw()->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(30, 0));
    robot200.raw()->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(30, 0));
    clouds7.raw()->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(30, 0));
    std::this_thread::sleep_for(std::chrono::seconds(1));
  }
  colrio::qos::destroy_participant(participant);
  return 0;
}
