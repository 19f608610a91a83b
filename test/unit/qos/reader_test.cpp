// qos::Reader hands samples to its worker through a bounded queue. When the worker falls behind,
// samples wait in the DDS reader's history, one instance per robot; the reader must then take
// the robots in turn. Fast DDS takes the next sample from the instance with the smallest handle,
// so a server behind on keyframes took one robot's whole history before another robot's first
// (seen in missions: a robot's first keyframe 44-149 s late).
#include <gtest/gtest.h>

#include <chrono>
#include <map>
#include <memory>
#include <thread>
#include <vector>

#include <colrio/msgs/NodeStatusPubSubTypes.h>
#include <colrio/msgs/RangeBatchPubSubTypes.h>
#include <colrio/qos/endpoint.hpp>
#include <colrio/qos/participant.hpp>

#include "test_participant.hpp"

namespace fdds = eprosima::fastdds::dds;
using namespace colrio;
using colrio::qos::testing::participant;

TEST(Reader, TakesTheRobotsInTurnWhenItsWorkerFallsBehind) {
  auto* publisher = participant()->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
  auto* subscriber = participant()->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
  ASSERT_NE(publisher, nullptr);
  ASSERT_NE(subscriber, nullptr);
  qos::Traffic traffic;
  constexpr std::size_t kCapacity = 2;
  auto reader = std::make_unique<qos::Reader<msgs::RangeBatch, msgs::RangeBatchPubSubType>>(
      participant(), subscriber, "colrio/test/turns", qos::profile::kRangeReader, traffic, kCapacity);
  std::vector<std::unique_ptr<qos::Writer<msgs::RangeBatch, msgs::RangeBatchPubSubType>>> writers;
  for (int i = 0; i < 3; ++i)
    writers.push_back(std::make_unique<qos::Writer<msgs::RangeBatch, msgs::RangeBatchPubSubType>>(
        participant(), publisher, "colrio/test/turns", qos::profile::kRangeWriter, traffic));

  // Each robot's whole backlog is written before the worker takes anything.
  constexpr std::uint32_t kPerRobot = 30;
  for (std::uint16_t robot = 0; robot < 3; ++robot)
    for (std::uint32_t k = 0; k < kPerRobot; ++k) {
      msgs::RangeBatch batch;
      batch.robot_id(robot);
      batch.batch_index(k);
      ASSERT_TRUE(writers[robot]->write(batch));
    }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (reader->queued() + reader->raw()->get_unread_count() < 3 * kPerRobot &&
         std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_EQ(reader->queued() + reader->raw()->get_unread_count(), 3 * kPerRobot) << "not every sample arrived";

  std::vector<std::uint16_t> order;
  std::map<std::uint16_t, std::uint32_t> next;  // each robot's samples keep their order
  qos::Received<msgs::RangeBatch> item;
  while (order.size() < 3 * kPerRobot && reader->pop(item, std::chrono::milliseconds(2000))) {
    EXPECT_EQ(item.msg.batch_index(), next[item.msg.robot_id()]++) << "robot " << item.msg.robot_id();
    order.push_back(item.msg.robot_id());
  }
  ASSERT_EQ(order.size(), 3 * kPerRobot);
  // After the samples the queue held: strictly in turn while every robot has some waiting.
  std::map<std::uint16_t, int> taken;
  for (std::size_t i = kCapacity; i < kCapacity + 30; ++i) {
    ++taken[order[i]];
    EXPECT_NE(order[i], order[i - 1]) << "sample " << i << ": robot " << order[i] << " twice in a row";
  }
  for (std::uint16_t robot = 0; robot < 3; ++robot) EXPECT_NEAR(taken[robot], 10, 1) << "robot " << robot;

  writers.clear();
  reader.reset();
  participant()->delete_publisher(publisher);
  participant()->delete_subscriber(subscriber);
}

// Every node of the largest swarm the keyframe and range readers admit (64 robots, their
// max_instances) and the server, whose own status its reader also sees, reach the status reader.
// With Fast DDS's default of 10 instances per reader, the 11th node of a 10-robot run never did.
TEST(Reader, StatusReaderHearsEveryNodeOfTheLargestSwarm) {
  auto* publisher = participant()->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
  auto* subscriber = participant()->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
  ASSERT_NE(publisher, nullptr);
  ASSERT_NE(subscriber, nullptr);
  qos::Traffic traffic;
  constexpr int kNodes = 64 + 1;
  auto reader = std::make_unique<qos::Reader<msgs::NodeStatus, msgs::NodeStatusPubSubType>>(
      participant(), subscriber, "colrio/test/status", qos::profile::kStatusReader, traffic, 4 * kNodes);
  std::vector<std::unique_ptr<qos::Writer<msgs::NodeStatus, msgs::NodeStatusPubSubType>>> writers;
  for (int i = 0; i < kNodes; ++i)
    writers.push_back(std::make_unique<qos::Writer<msgs::NodeStatus, msgs::NodeStatusPubSubType>>(
        participant(), publisher, "colrio/test/status", qos::profile::kStatusWriter, traffic));
  std::map<std::uint16_t, int> heard;
  qos::Received<msgs::NodeStatus> item;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  // Best effort: a status is sent again each round, as nodes do every second, until all are heard.
  while (static_cast<int>(heard.size()) < kNodes && std::chrono::steady_clock::now() < deadline) {
    for (int i = 0; i < kNodes; ++i) {
      msgs::NodeStatus s;
      s.schema_version(msgs::NODE_STATUS_SCHEMA_VERSION);
      s.node_id(static_cast<std::uint16_t>(i == kNodes - 1 ? msgs::SERVER_NODE_ID : i));
      writers[static_cast<std::size_t>(i)]->write(s);
    }
    while (reader->pop(item, std::chrono::milliseconds(200))) ++heard[item.msg.node_id()];
  }
  EXPECT_EQ(static_cast<int>(heard.size()), kNodes) << "nodes heard: " << heard.size();
  EXPECT_EQ(heard.count(msgs::SERVER_NODE_ID), 1u);

  writers.clear();
  reader.reset();
  participant()->delete_publisher(publisher);
  participant()->delete_subscriber(subscriber);
}
