// SwarmMapper input handling without clouds: odometry chains, what is kept aside (keyframes
// without a descriptor, ranges to robots that never appear), what is refused, and the gates that
// drop ranges before they reach the graph.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "colrio/backend/swarm_mapper.hpp"

using namespace colrio;

namespace {

backend::MapperKeyframe keyframe(std::uint16_t robot, std::uint32_t index, double x) {
  backend::MapperKeyframe k;
  k.robot = robot;
  k.session = 1;
  k.index = index;
  k.stamp = index;
  k.odom_T_body.translation() = Eigen::Vector3d(x, 0.0, 0.0);
  return k;
}

backend::MapperRange range(std::uint16_t robot, std::uint16_t peer, double stamp, double distance, float quality) {
  backend::MapperRange r;
  r.robot = robot;
  r.session = 1;
  r.peer = peer;
  r.stamp = stamp;
  r.distance = distance;
  r.quality = quality;
  return r;
}

}  // namespace

TEST(SwarmMapper, OdometryChainIsKeptAndTheFirstRobotDefinesTheWorld) {
  backend::SwarmMapper mapper;
  for (std::uint32_t i = 0; i < 5; ++i) mapper.add_keyframe(keyframe(0, i, 1.0 * i));
  const auto u = mapper.update();
  EXPECT_TRUE(u.solved);
  const auto e = mapper.estimates();
  ASSERT_EQ(e.size(), 1u);
  EXPECT_TRUE(e[0].aligned);
  ASSERT_EQ(e[0].world_T_body.size(), 5u);
  for (std::uint32_t i = 0; i < 5; ++i) EXPECT_NEAR(e[0].world_T_body[i].translation().x(), 1.0 * i, 1e-9);
  EXPECT_EQ(mapper.counters().keyframes, 5u);
  // No descriptor was sent: every keyframe is kept aside from place recognition, none is lost.
  EXPECT_EQ(mapper.counters().keyframes_without_descriptor, 5u);
}

TEST(SwarmMapper, ASecondRobotStaysInItsOwnFrameUntilSomethingAlignsIt) {
  backend::SwarmMapper mapper;
  for (std::uint32_t i = 0; i < 3; ++i) mapper.add_keyframe(keyframe(0, i, i));
  for (std::uint32_t i = 0; i < 3; ++i) mapper.add_keyframe(keyframe(1, i, 10.0 + i));
  mapper.update();
  const auto e = mapper.estimates();
  ASSERT_EQ(e.size(), 2u);
  EXPECT_TRUE(e[0].aligned);
  EXPECT_FALSE(e[1].aligned);
  EXPECT_NEAR(e[1].world_T_body[2].translation().x(), 12.0, 1e-9);  // its odometry, untouched
}

TEST(SwarmMapper, RangesToUnknownRobotsWaitAndBadRangesAreCounted) {
  backend::SwarmMapper mapper;
  for (std::uint32_t i = 0; i < 3; ++i) mapper.add_keyframe(keyframe(0, i, i));
  mapper.add_range(range(0, 7, 1.0, 5.0, 0.9));   // robot 7 never sent a keyframe
  mapper.add_range(range(0, 7, 1.5, 5.0, 0.1));   // likely NLOS
  mapper.add_range(range(0, 7, 1.6, 0.2, 0.9));   // below the minimum range
  mapper.add_range(range(0, 7, 1.7, std::numeric_limits<double>::quiet_NaN(), 0.9));
  EXPECT_NO_THROW(mapper.update());
  const auto& c = mapper.counters();
  EXPECT_EQ(c.ranges_received, 4u);
  EXPECT_EQ(c.ranges_low_quality, 1u);
  EXPECT_EQ(c.ranges_too_short, 1u);
  EXPECT_EQ(c.ranges_invalid, 1u);
  EXPECT_EQ(c.ranges_waiting, 1u);
  EXPECT_EQ(c.ranges_added, 0u);
}

TEST(SwarmMapper, RefusesNonFinitePosesAndIndicesThatDoNotIncrease) {
  backend::SwarmMapper mapper;
  mapper.add_keyframe(keyframe(0, 4, 0.0));
  EXPECT_THROW(mapper.add_keyframe(keyframe(0, 4, 1.0)), std::invalid_argument);
  EXPECT_THROW(mapper.add_keyframe(keyframe(0, 2, 1.0)), std::invalid_argument);
  auto bad = keyframe(0, 5, 0.0);
  bad.odom_T_body.translation().x() = std::numeric_limits<double>::infinity();
  EXPECT_THROW(mapper.add_keyframe(bad), std::invalid_argument);
  EXPECT_EQ(mapper.counters().keyframes, 1u);
  // A new session of the same robot is a new trajectory: its indices start again.
  auto next = keyframe(0, 0, 0.0);
  next.session = 2;
  EXPECT_NO_THROW(mapper.add_keyframe(next));
  EXPECT_EQ(mapper.estimates().size(), 2u);
}
