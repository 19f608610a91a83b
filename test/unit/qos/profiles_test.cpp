#include <gtest/gtest.h>

#include <fstream>

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>

#include <colrio/msgs/KeyframePubSubTypes.h>
#include <colrio/qos/config.hpp>
#include <colrio/msgs/NodeStatusPubSubTypes.h>
#include <colrio/qos/endpoint.hpp>
#include <colrio/qos/node_status.hpp>
#include <colrio/qos/participant.hpp>

#include "test_participant.hpp"

namespace fdds = eprosima::fastdds::dds;
using namespace colrio::qos;

using colrio::qos::testing::participant;

TEST(QosProfiles, EveryEndpointProfileLoads) {
  auto* publisher = participant()->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
  auto* subscriber = participant()->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
  ASSERT_NE(publisher, nullptr);
  ASSERT_NE(subscriber, nullptr);

  const auto keyframe_writer = writer_qos(publisher, profile::kKeyframeWriter);
  EXPECT_EQ(keyframe_writer.reliability().kind, fdds::RELIABLE_RELIABILITY_QOS);
  EXPECT_EQ(keyframe_writer.durability().kind, fdds::TRANSIENT_LOCAL_DURABILITY_QOS);
  EXPECT_EQ(keyframe_writer.history().kind, fdds::KEEP_LAST_HISTORY_QOS);
  EXPECT_EQ(keyframe_writer.publish_mode().kind, fdds::ASYNCHRONOUS_PUBLISH_MODE);
  EXPECT_EQ(keyframe_writer.liveliness().kind, fdds::MANUAL_BY_TOPIC_LIVELINESS_QOS);

  const auto keyframe_reader = reader_qos(subscriber, profile::kKeyframeReader);
  EXPECT_EQ(keyframe_reader.history().kind, fdds::KEEP_ALL_HISTORY_QOS);
  EXPECT_EQ(keyframe_reader.durability().kind, fdds::TRANSIENT_LOCAL_DURABILITY_QOS);
  // What a server killed with a full reader had taken but not journaled is still in the robots'
  // histories (docs/ARCHITECTURE.md, the recovery path), with room for what came while it was away.
  EXPECT_GE(keyframe_writer.history().depth, 2 * keyframe_reader.resource_limits().max_samples_per_instance);
  const auto range_writer = writer_qos(publisher, profile::kRangeWriter);
  EXPECT_EQ(range_writer.history().depth, keyframe_writer.history().depth);
  // A keyframe's cloud is recovered with its pose part: the same history and durability.
  const auto cloud_writer = writer_qos(publisher, profile::kKeyframeCloudWriter);
  EXPECT_EQ(cloud_writer.history().depth, keyframe_writer.history().depth);
  EXPECT_EQ(cloud_writer.durability().kind, fdds::TRANSIENT_LOCAL_DURABILITY_QOS);
  EXPECT_EQ(cloud_writer.reliability().kind, fdds::RELIABLE_RELIABILITY_QOS);
  const auto cloud_reader = reader_qos(subscriber, profile::kKeyframeCloudReader);
  EXPECT_EQ(cloud_reader.history().kind, fdds::KEEP_ALL_HISTORY_QOS);
  EXPECT_GE(cloud_writer.history().depth, 2 * cloud_reader.resource_limits().max_samples_per_instance);
  // Receipts are cumulative: only the newest matters.
  const auto receipt_writer = writer_qos(publisher, profile::kReceiptWriter);
  EXPECT_EQ(receipt_writer.reliability().kind, fdds::BEST_EFFORT_RELIABILITY_QOS);
  EXPECT_EQ(receipt_writer.history().depth, 1);
  EXPECT_EQ(reader_qos(subscriber, profile::kReceiptReader).history().depth, 1);

  const auto correction_writer = writer_qos(publisher, profile::kCorrectionWriter);
  EXPECT_EQ(correction_writer.history().depth, 1);
  EXPECT_EQ(correction_writer.durability().kind, fdds::TRANSIENT_LOCAL_DURABILITY_QOS);
  EXPECT_EQ(reader_qos(subscriber, profile::kCorrectionReader).history().depth, 1);

  EXPECT_EQ(writer_qos(publisher, profile::kRangeWriter).reliability().kind, fdds::RELIABLE_RELIABILITY_QOS);
  EXPECT_EQ(reader_qos(subscriber, profile::kRangeReader).reliability().kind, fdds::RELIABLE_RELIABILITY_QOS);
  EXPECT_EQ(writer_qos(publisher, profile::kStatusWriter).reliability().kind, fdds::BEST_EFFORT_RELIABILITY_QOS);
  EXPECT_EQ(reader_qos(subscriber, profile::kStatusReader).reliability().kind, fdds::BEST_EFFORT_RELIABILITY_QOS);

  const auto world_pose_writer = writer_qos(publisher, profile::kWorldPoseWriter);
  EXPECT_EQ(world_pose_writer.reliability().kind, fdds::BEST_EFFORT_RELIABILITY_QOS);
  EXPECT_EQ(world_pose_writer.history().depth, 1);
  EXPECT_EQ(world_pose_writer.durability().kind, fdds::VOLATILE_DURABILITY_QOS);
  EXPECT_EQ(reader_qos(subscriber, profile::kWorldPoseReader).history().depth, 1);

  participant()->delete_publisher(publisher);
  participant()->delete_subscriber(subscriber);
}

TEST(QosProfiles, UnknownProfileIsAnError) {
  auto* publisher = participant()->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
  EXPECT_THROW(writer_qos(publisher, "colrio.no_such.writer"), QosError);
  participant()->delete_publisher(publisher);
}

TEST(QosProfiles, FlowControllerRegisteredWhenRateLimited) {
  fdds::DomainParticipantQos qos = participant()->get_qos();
  ASSERT_EQ(qos.flow_controllers().size(), 1u);
  EXPECT_STREQ(qos.flow_controllers().front()->name, kKeyframeFlowController);
  EXPECT_EQ(qos.flow_controllers().front()->max_bytes_per_period, 50000);  // 500 kB/s over 100 ms
  // A writer can use it.
  auto* publisher = participant()->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
  Traffic traffic;
  Writer<colrio::msgs::KeyframeCloud, colrio::msgs::KeyframeCloudPubSubType> writer(
      participant(), publisher, topic::kKeyframeCloud, profile::kKeyframeCloudWriter, traffic, kKeyframeFlowController);
  EXPECT_STREQ(writer.raw()->get_qos().publish_mode().flow_controller_name, kKeyframeFlowController);
}

TEST(QosProfiles, BadParticipantSettingsAreErrors) {
  ParticipantConfig config;
  config.transport = "carrier_pigeon";
  EXPECT_THROW(create_participant(config), QosError);
  config.transport = "udp";
  config.domain_id = 300;
  EXPECT_THROW(create_participant(config), QosError);
  config.domain_id = 0;
  config.transport = "discovery_client";
  config.discovery_server = "localhost";  // no port
  EXPECT_THROW(create_participant(config), QosError);
  config.discovery_server = "not-an-ip:11811";
  EXPECT_THROW(create_participant(config), QosError);
  config.discovery_server = "127.0.0.1:99999";
  EXPECT_THROW(create_participant(config), QosError);
}

TEST(QosProfiles, MissingProfilesFileIsAnError) {
  try {
    load_profiles("/nonexistent/profiles.xml");
    FAIL() << "no error";
  } catch (const QosError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/profiles.xml"), std::string::npos) << e.what();
  }
}

TEST(QosProfiles, CorrectionTopicPerRobot) {
  EXPECT_EQ(topic::correction(0), "colrio/correction/0");
  EXPECT_EQ(topic::correction(12), "colrio/correction/12");
}

TEST(Traffic, CountsPerTopic) {
  Traffic traffic;
  traffic.topic("a").sent(100);
  traffic.topic("a").sent(50);
  traffic.topic("b").received(7);
  const auto snapshot = traffic.snapshot();
  ASSERT_EQ(snapshot.size(), 2u);
  EXPECT_EQ(snapshot[0].topic, "a");
  EXPECT_EQ(snapshot[0].bytes_sent, 150u);
  EXPECT_EQ(snapshot[0].samples_sent, 2u);
  EXPECT_EQ(snapshot[1].bytes_received, 7u);
  EXPECT_EQ(snapshot[1].samples_received, 1u);
}

TEST(Traffic, SerializedSizeMatchesTheWire) {
  colrio::msgs::KeyframeCloud kf;
  kf.cloud().resize(1000);
  const std::uint32_t size = serialized_size<colrio::msgs::KeyframeCloudPubSubType>(kf);
  colrio::msgs::KeyframeCloudPubSubType type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(size);
  ASSERT_TRUE(type.serialize(&kf, &payload));
  EXPECT_EQ(payload.length, size);
}

TEST(NodeStatus, CarriesTrafficAndCountersWithinTheIdlBounds) {
  Traffic traffic;
  for (int i = 0; i < 20; ++i) traffic.topic("topic" + std::to_string(100 + i)).sent(10 + i);
  ProcessStats process;
  auto status = make_node_status(3, 77, process, traffic);
  EXPECT_EQ(status.node_id(), 3);
  EXPECT_EQ(status.session_id(), 77u);
  EXPECT_EQ(status.schema_version(), colrio::msgs::NODE_STATUS_SCHEMA_VERSION);
  ASSERT_EQ(status.traffic().size(), 16u);
  EXPECT_EQ(status.traffic()[0].topic(), "topic100");
  EXPECT_EQ(status.traffic()[0].bytes_sent(), 10u);
  EXPECT_GT(status.rss_bytes(), 0u);
  for (int i = 0; i < 70; ++i) add_counter(status, "c" + std::to_string(i), i);
  ASSERT_EQ(status.counters().size(), 64u);
  EXPECT_EQ(status.counters()[5].value(), 5u);
  // It serialises: the bounded sequences are respected.
  colrio::msgs::NodeStatusPubSubType type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(serialized_size<colrio::msgs::NodeStatusPubSubType>(status));
  EXPECT_TRUE(type.serialize(&status, &payload));
}
