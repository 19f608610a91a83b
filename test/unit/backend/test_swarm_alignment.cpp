// SwarmMapper's checks before a set of inter-robot loops fixes a robot's frame: a set along one
// straight stretch (where repeated structure aliases) waits for a turn or for the UWB ranges to
// confirm it, and a set the ranges contradict is refused. Loops come pre-verified (add_loop).
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <stdexcept>
#include <string>

#include "colrio/backend/swarm_mapper.hpp"

using namespace colrio;

namespace {

// Robot 0 drives `path`; robot 1 drives the same path 5 m to its left, its odometry starting at
// its own first pose. Both keep their heading, so loops and ranges are easy to state.
struct TwoRobots {
  std::function<Eigen::Vector3d(int)> path;
  int keyframes = 40;
  Eigen::Vector3d offset{0.0, 5.0, 0.0};

  void add_keyframes(backend::SwarmMapper& m) const {
    for (int i = 0; i < keyframes; ++i) {
      for (std::uint16_t robot = 0; robot < 2; ++robot) {
        backend::MapperKeyframe k;
        k.robot = robot;
        k.session = 1;
        k.index = static_cast<std::uint32_t>(i);
        k.stamp = i;
        k.odom_T_body.translation() = path(i) - path(0);
        m.add_keyframe(k);
      }
    }
  }
  // A loop from robot 0's keyframe i to robot 1's, claiming robot 1 is `claimed` from robot 0.
  backend::MapperLoop loop(int i, const Eigen::Vector3d& claimed) const {
    backend::MapperLoop l;
    l.robot_a = 0, l.session_a = 1, l.index_a = static_cast<std::uint32_t>(i);
    l.robot_b = 1, l.session_b = 1, l.index_b = static_cast<std::uint32_t>(i);
    l.a_T_b.translation() = claimed;
    l.covariance = backend::Matrix6d::Identity() * 1e-6;
    return l;
  }
  void add_ranges(backend::SwarmMapper& m, double distance) const {
    for (int i = 1; i < keyframes; ++i) {
      backend::MapperRange r;
      r.robot = 1, r.session = 1, r.peer = 0;
      r.stamp = i;
      r.distance = distance;
      r.quality = 1.0f;
      r.keyframe_index = static_cast<std::uint32_t>(i);
      m.add_range(r);
    }
  }
};

Eigen::Vector3d straight(int i) { return {1.0 * i, 0.0, 0.0}; }
Eigen::Vector3d with_turn(int i) { return i < 20 ? Eigen::Vector3d(i, 0.0, 0.0) : Eigen::Vector3d(20.0, i - 20.0, 0.0); }

bool robot1_aligned(const backend::SwarmMapper& m) {
  for (const auto& e : m.estimates())
    if (e.robot == 1) return e.aligned;
  return false;
}

backend::SwarmMapperConfig no_range_alignment() {
  backend::SwarmMapperConfig c;
  c.range_alignment.min_ranges = 1000;  // these tests are about loop sets; ranges only check them
  return c;
}

}  // namespace

TEST(SwarmMapperAlignment, LoopsAlongOneStraightStretchWaitWithoutRanges) {
  const TwoRobots s{straight};
  backend::SwarmMapperConfig config = no_range_alignment();
  config.ranges = false;
  backend::SwarmMapper m(config);
  s.add_keyframes(m);
  for (const int i : {10, 15, 20, 25}) m.add_loop(s.loop(i, s.offset));
  m.update();
  EXPECT_FALSE(robot1_aligned(m));
  EXPECT_EQ(m.counters().alignments, 0u);
  EXPECT_EQ(m.counters().inter_waiting, 4u);  // kept for a later turn, not thrown away
}

TEST(SwarmMapperAlignment, LoopsAlongOneStraightStretchJoinWhenTheRangesConfirm) {
  const TwoRobots s{straight};
  backend::SwarmMapper m(no_range_alignment());
  s.add_keyframes(m);
  s.add_ranges(m, 5.0);
  for (const int i : {10, 15, 20, 25}) m.add_loop(s.loop(i, s.offset));
  m.update();
  EXPECT_TRUE(robot1_aligned(m));
  EXPECT_EQ(m.counters().alignments, 1u);
  const auto e = m.estimates();
  EXPECT_NEAR((e[1].world_T_body[30].translation() - (straight(30) - straight(0) + s.offset)).norm(), 0.0, 1e-3);
}

TEST(SwarmMapperAlignment, SpreadLoopsJoinWithoutRanges) {
  const TwoRobots s{with_turn};
  backend::SwarmMapperConfig config = no_range_alignment();
  config.ranges = false;
  backend::SwarmMapper m(config);
  s.add_keyframes(m);
  for (const int i : {5, 12, 28, 36}) m.add_loop(s.loop(i, s.offset));
  m.update();
  EXPECT_TRUE(robot1_aligned(m));
}

TEST(SwarmMapperAlignment, ALoopSetTheRangesContradictIsRefused) {
  // Aliasing: every loop places robot 1 12 m further along than it is, consistently.
  const TwoRobots s{with_turn};
  backend::SwarmMapper m(no_range_alignment());
  s.add_keyframes(m);
  s.add_ranges(m, 5.0);
  for (const int i : {5, 12, 28, 36}) m.add_loop(s.loop(i, s.offset + Eigen::Vector3d(12.0, 0.0, 0.0)));
  m.update();
  EXPECT_FALSE(robot1_aligned(m));
  EXPECT_EQ(m.counters().alignments_vetoed_by_ranges, 1u);
  EXPECT_EQ(m.counters().inter_waiting, 0u);  // the refused set is dropped
  EXPECT_NE(m.counters().last_alignment.find("refused"), std::string::npos) << m.counters().last_alignment;
}

TEST(SwarmMapperAlignment, BadLoopsAreRefusedWithAReason) {
  const TwoRobots s{straight};
  backend::SwarmMapper m;
  s.add_keyframes(m);
  auto message = [&](const backend::MapperLoop& l) {
    try {
      m.add_loop(l);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  backend::MapperLoop unknown = s.loop(5, s.offset);
  unknown.index_b = 400;
  EXPECT_NE(message(unknown).find("unknown keyframe 400 of robot 1"), std::string::npos) << message(unknown);
  backend::MapperLoop nan = s.loop(5, s.offset);
  nan.a_T_b.translation().x() = std::nan("");
  EXPECT_NE(message(nan).find("not finite"), std::string::npos);
  backend::MapperLoop singular = s.loop(5, s.offset);
  singular.covariance.setZero();
  EXPECT_NE(message(singular).find("positive definite"), std::string::npos);
  EXPECT_EQ(message(s.loop(5, s.offset)), "");
}
