// SwarmMapper's checks before a set of inter-robot loops fixes a robot's frame: a set along one
// straight stretch or along parallel ones (where repeated structure aliases) waits for a turn or
// for the UWB ranges to confirm it, and a set the ranges contradict is refused. Loops come pre-verified (add_loop).
// Then a robot joined by ranges alone: the ranges' own pose samples, and its gravity prior.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <initializer_list>
#include <random>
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
      r.keyframe_index = static_cast<std::uint32_t>(i);
      m.add_range(r);
    }
  }
};

Eigen::Vector3d straight(int i) { return {1.0 * i, 0.0, 0.0}; }
Eigen::Vector3d with_turn(int i) { return i < 20 ? Eigen::Vector3d(i, 0.0, 0.0) : Eigen::Vector3d(20.0, i - 20.0, 0.0); }
// East along y = 0, 6 m north, back west along y = 6: two parallel stretches.
Eigen::Vector3d there_and_back(int i) {
  if (i < 15) return {1.0 * i, 0.0, 0.0};
  if (i < 21) return {14.0, i - 14.0, 0.0};
  return {14.0 - (i - 20), 6.0, 0.0};
}
// A circle of 20 m radius (a drone's loop): the direction of travel turns 2.9 degrees per metre.
Eigen::Vector3d arc(int i) { return {20.0 * std::sin(i / 20.0), 20.0 * (1.0 - std::cos(i / 20.0)), 0.0}; }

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

/// Robot 1 after one update with loops at keyframes `at`, each claiming the true offset, and no
/// UWB.
struct LoopsAlone {
  bool aligned = false;
  backend::MapperCounters counters;
};
LoopsAlone loops_alone(const TwoRobots& s, std::initializer_list<int> at) {
  backend::SwarmMapperConfig config = no_range_alignment();
  config.ranges = false;
  backend::SwarmMapper m(config);
  s.add_keyframes(m);
  for (const int i : at) m.add_loop(s.loop(i, s.offset));
  m.update();
  return {robot1_aligned(m), m.counters()};
}

}  // namespace

TEST(SwarmMapperAlignment, LoopsAlongOneStraightStretchWaitWithoutRanges) {
  const LoopsAlone o = loops_alone(TwoRobots{straight}, {10, 15, 20, 25});
  EXPECT_FALSE(o.aligned);
  EXPECT_EQ(o.counters.alignments, 0u);
  EXPECT_EQ(o.counters.inter_waiting, 4u);  // kept for a later turn, not thrown away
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

TEST(SwarmMapperAlignment, LoopsAcrossATurnJoinWithoutRanges) {
  const LoopsAlone o = loops_alone(TwoRobots{with_turn}, {12, 28});  // one on either side of the corner
  EXPECT_TRUE(o.aligned);
  EXPECT_EQ(o.counters.world_moves, 0u);
}

TEST(SwarmMapperAlignment, LoopsAlongAnArcJoinWithoutRanges) {
  // 17 m of arc apart, so their directions differ by 49 degrees, while across the line through
  // them they spread by 0.8 m (standard deviation), as the uav10 drones' loop sets do.
  EXPECT_TRUE(loops_alone(TwoRobots{arc}, {5, 14, 22}).aligned);
}

TEST(SwarmMapperAlignment, LoopsOnParallelStretchesWaitWithoutRanges) {
  // 6 m apart across the direction of travel, but a shift along it would fit both stretches.
  const LoopsAlone o = loops_alone(TwoRobots{there_and_back}, {5, 10, 26, 32});
  EXPECT_FALSE(o.aligned);
  EXPECT_EQ(o.counters.inter_waiting, 4u);
}

TEST(SwarmMapperAlignment, TwoRobotsThatShareAFrameTakeTheWorldFromALoneFirstRobot) {
  // Robot 5 comes first (its odometry frame is the world) and meets nobody; robots 0 and 1 share
  // four loops. The world moves to robot 0, robot 1 joins it, robot 5 waits in its own frame.
  const TwoRobots s{with_turn};
  backend::SwarmMapperConfig config = no_range_alignment();
  config.ranges = false;
  backend::SwarmMapper m(config);
  for (std::uint32_t i = 0; i < 10; ++i) {
    backend::MapperKeyframe k;
    k.robot = 5, k.session = 1, k.index = i, k.stamp = i;
    k.odom_T_body.translation() = Eigen::Vector3d(i, 0.0, 0.0);
    m.add_keyframe(k);
  }
  EXPECT_EQ(m.world_root(), std::make_pair(std::uint16_t(5), std::uint32_t(1)));
  s.add_keyframes(m);
  for (const int i : {5, 12, 28, 36}) m.add_loop(s.loop(i, s.offset));
  m.update();
  EXPECT_EQ(m.counters().world_moves, 1u) << m.counters().last_alignment;
  EXPECT_EQ(m.world_root(), std::make_pair(std::uint16_t(0), std::uint32_t(1)));  // what a restarted server waits for
  for (const auto& e : m.estimates()) {
    EXPECT_EQ(e.aligned, e.robot != 5) << "robot " << e.robot;
    if (e.robot == 1) {  // in robot 0's odometry frame, the world now
      EXPECT_NEAR((e.world_T_body[30].translation() - (with_turn(30) - with_turn(0) + s.offset)).norm(), 0.0, 1e-3);
    }
  }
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

namespace {

// Two robots on circles (robot 1's odometry frame rotated and shifted against robot 0's, the
// world), body x along the direction of travel, optionally over hills.
struct TwoCircles {
  bool hills = false;
  Eigen::Vector3d arm = Eigen::Vector3d::Zero();  // antenna, both robots
  int keyframes = 40;
  /// Robot 1 stops here (s, and at its keyframe of this index, its last), ranging on: a drone
  /// hovering after its flight. Negative: it never stops.
  int robot1_stops_at = -1;
  int ranges_per_second = 9;  ///< 0.1 s apart, the two radios taking turns
  double first_range_s = 0.06;  ///< after each keyframe
  /// Robot 1 flies this high (m, both circles level); with `clouds`, each keyframe carries a cloud
  /// of the flat ground at z = -0.5 (a 21 x 21 m grid) and of a pole beside it.
  double robot1_height = 0.0;
  bool clouds = false;
  /// The ground under robot 1 is this much higher than robot 0's (its LiDAR sees it that much
  /// closer): a height offset taken from the ground as level between the robots is off by it.
  double robot1_ground_rise = 0.0;
  Eigen::Vector2d robot1_centre{15.0, 5.0};  ///< of its circle, m (robot 0's: the origin)
  /// With the keyframes of this index (negative: none), a loop from robot 0's keyframe to robot
  /// 1's with their true relative pose.
  int loop_at = -1;

  int last_keyframe(int robot, int k) const { return robot == 1 && robot1_stops_at >= 0 ? std::min(k, robot1_stops_at) : k; }
  Eigen::Isometry3d truth(int robot, double t) const {
    if (robot == 1 && robot1_stops_at >= 0) t = std::min(t, double(robot1_stops_at));
    const Eigen::Vector2d centre = robot == 0 ? Eigen::Vector2d(0.0, 0.0) : robot1_centre;
    const double radius = robot == 0 ? 10.0 : 8.0, rate = robot == 0 ? 0.1 : -0.12, a = rate * t;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = Eigen::Vector3d(centre.x() + radius * std::cos(a), centre.y() + radius * std::sin(a),
                                      robot == 1 ? robot1_height : 0.0);
    if (hills) T.translation().z() = robot == 0 ? 1.0 - std::cos(0.15 * t) : 1.5 * std::sin(0.2 * t);
    T.linear() = Eigen::AngleAxisd(a + (rate > 0 ? M_PI / 2 : -M_PI / 2), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    return T;
  }
  Eigen::Isometry3d odom(int robot, double t) const { return truth(robot, 0.0).inverse() * truth(robot, t); }

  // Keyframes once a second; ranges at 9 Hz (by default), none of them within 50 ms of a keyframe, each with its measuring robot's pose (keyframe plus odometry offset).
  // An update every ten keyframes, as the server's periodic solve, and its final whole-graph solve.
  void feed(backend::SwarmMapper& m, double range_sigma) const {
    std::mt19937 rng(7);
    std::normal_distribution<double> noise(0.0, range_sigma);
    for (int k = 0; k < keyframes; ++k) {
      for (std::uint16_t robot = 0; robot < 2; ++robot) {
        if (last_keyframe(robot, k) < k) continue;
        backend::MapperKeyframe kf;
        kf.robot = robot;
        kf.session = 1;
        kf.index = static_cast<std::uint32_t>(k);
        kf.stamp = k;
        kf.odom_T_body = odom(robot, k);
        if (clouds) {
          const double h = truth(robot, k).translation().z() + 0.5 - (robot == 1 ? robot1_ground_rise : 0.0);
          for (int x = -10; x <= 10; ++x)
            for (int y = -10; y <= 10; ++y) kf.cloud.xyz.emplace_back(float(x), float(y), float(-h));
          for (int z = 0; z < 40; ++z) kf.cloud.xyz.emplace_back(3.0f, 0.0f, float(-h + 0.1 * z));
        }
        m.add_keyframe(kf);
      }
      if (k == loop_at) {
        backend::MapperLoop l;
        l.robot_a = 0, l.session_a = 1, l.index_a = static_cast<std::uint32_t>(k);
        l.robot_b = 1, l.session_b = 1, l.index_b = static_cast<std::uint32_t>(k);
        l.a_T_b = truth(0, k).inverse() * truth(1, k);
        l.covariance = backend::Matrix6d::Identity() * 1e-6;
        m.add_loop(l);
      }
      for (int j = 0; k + 1 < keyframes && j < ranges_per_second; ++j) {
        const double t = k + first_range_s + 0.1 * j;
        backend::MapperRange r;
        r.robot = static_cast<std::uint16_t>(j % 2), r.session = 1, r.peer = static_cast<std::uint16_t>(1 - j % 2);
        r.stamp = t;
        r.distance = (truth(0, t) * arm - truth(1, t) * arm).norm() + noise(rng);
        const int from_keyframe = last_keyframe(r.robot, k);
        r.keyframe_index = static_cast<std::uint32_t>(from_keyframe);
        r.keyframe_T_body = odom(r.robot, from_keyframe).inverse() * odom(r.robot, t);
        m.add_range(r);
      }
      if (k % 10 == 9) m.update();
    }
    m.finish();
  }
};

// Every keyframe of robot 1 within 2 cm of its truth in robot 0's frame.
void expect_robot1_on_its_truth(const backend::SwarmMapper& m, const TwoCircles& s) {
  const auto e = m.estimates();
  const Eigen::Isometry3d world_T_truth = s.truth(0, 0.0).inverse();
  for (std::size_t i = 0; i < e[1].world_T_body.size(); ++i)
    EXPECT_LT((e[1].world_T_body[i].translation() - (world_T_truth * s.truth(1, e[1].stamps[i])).translation()).norm(),
              0.02)
        << "keyframe " << i;
}

}  // namespace

TEST(SwarmMapperAlignment, RangesBetweenKeyframesAlignARobotByTheirOwnPoseSamples) {
  // No range is near a keyframe: the other end of each is interpolated between its robot's own
  // range times, not between keyframes.
  const TwoCircles s;
  backend::SwarmMapper m;
  s.feed(m, 0.0);
  ASSERT_TRUE(robot1_aligned(m)) << m.counters().last_range_alignment;
  EXPECT_EQ(m.counters().range_alignments, 1u);
  expect_robot1_on_its_truth(m, s);
  EXPECT_GT(m.counters().ranges_added, 0u);  // then placed in the graph, peers from their samples
  EXPECT_EQ(m.counters().ranges_unsampled, 0u);
}

TEST(SwarmMapperAlignment, ARobotStartingHigherIsAlignedAtTheHeightItsLidarSeesAboveTheGround) {
  // Both fly level circles, so the ranges leave the height offset unobservable; robot 1 flies 4 m
  // higher. Each LiDAR saw the ground under its first keyframe: the offset is taken from there.
  TwoCircles s;
  s.robot1_height = 4.0;
  s.clouds = true;
  backend::SwarmMapper m;
  s.feed(m, 0.0);
  ASSERT_TRUE(robot1_aligned(m)) << m.counters().last_range_alignment;
  EXPECT_NE(m.counters().last_range_alignment.find("z = 4.0"), std::string::npos) << m.counters().last_range_alignment;
  expect_robot1_on_its_truth(m, s);
}

TEST(SwarmMapperAlignment, TheFirstLoopCorrectsTheHeightARangeAlignmentAssumed) {
  // Robot 1 flies 4 m higher, 60 m away, over ground that is 3 m higher than robot 0's: level
  // circles leave the height offset to the ground taken as level, 3 m off, and at 50-80 m the
  // ranges hardly see it (it lengthens them by 0.05-0.1 m, nearly the pair's bias). One loop,
  // found before the ranges fixed robot 1's frame, waits for it, then measures the height and
  // levels robot 1 onto it before GNC weighs it.
  TwoCircles s;
  s.robot1_centre = {60.0, 10.0};
  s.keyframes = 80;
  s.robot1_height = 4.0;
  s.robot1_ground_rise = 3.0;
  s.clouds = true;
  const auto height_error = [&](const backend::SwarmMapper& m) {
    double worst = 0.0;
    const auto e = m.estimates();
    for (std::size_t i = 0; i < e[1].world_T_body.size(); ++i)
      worst = std::max(worst, std::abs(e[1].world_T_body[i].translation().z() - s.truth(1, e[1].stamps[i]).translation().z()));
    return worst;
  };
  {
    backend::SwarmMapper m;
    s.feed(m, 0.05);
    ASSERT_TRUE(robot1_aligned(m)) << m.counters().last_range_alignment;
    EXPECT_NE(m.counters().last_range_alignment.find("z = 1.0"), std::string::npos) << m.counters().last_range_alignment;
    EXPECT_GT(height_error(m), 2.0);  // the ranges leave the assumption metres off
  }
  s.loop_at = 50;
  backend::SwarmMapper m;
  s.feed(m, 0.05);
  const auto& c = m.counters();
  EXPECT_EQ(c.range_alignments, 1u);
  EXPECT_EQ(c.height_levellings, 1u);
  EXPECT_EQ(c.inter_accepted, 1u);  // the loop that waited for the alignment
  EXPECT_EQ(c.inter_waiting, 0u);
  EXPECT_EQ(c.gnc_loop_outliers, 0u);
  EXPECT_LT(height_error(m), 0.05);
}

TEST(SwarmMapperAlignment, RangesToAndFromARobotThatStoppedArePlacedOncePerKeyframeOfTheMover) {
  // Robot 1 stops at 25 s (its last keyframe) and keeps ranging for 15 s while robot 0 moves on:
  // ranges to it are placed from its own samples, and its own ranges (all from its last keyframe)
  // once per keyframe of robot 0, none left waiting.
  TwoCircles s;
  s.robot1_stops_at = 25;
  s.ranges_per_second = 10;  // its own ranges, 0.2 s apart, are its only samples after the stop
  s.first_range_s = 0.05;
  backend::SwarmMapper m;
  s.feed(m, 0.0);
  ASSERT_TRUE(robot1_aligned(m)) << m.counters().last_range_alignment;
  const auto& c = m.counters();
  EXPECT_EQ(c.ranges_waiting, 0u);
  EXPECT_EQ(c.ranges_unsampled, 0u);
  // Robot 0's keyframes 25 to 38 each see both directions after the stop.
  std::size_t after_stop = 0;
  for (const auto& [id, entry] : m.graph().factors())
    if (const auto* f = std::get_if<backend::RangeFactor>(&entry.factor))
      after_stop += std::max(f->from & 0xffffffffu, f->to & 0xffffffffu) > 25 ? 1 : 0;
  EXPECT_GE(after_stop, 2u * 12u);
}

TEST(SwarmMapperAlignment, ARobotJoinedByRangesKeepsItsOdometrysTilt) {
  // Noisy ranges say little about the tilt of a joining trajectory (over hills, antennas half a
  // metre up, they touch it and their noise pulls it); its gravity-aligned odometry says it. The
  // gravity prior keeps roll and pitch.
  TwoCircles s;
  s.hills = true;
  s.arm = Eigen::Vector3d(0.0, 0.0, 0.5);
  const auto max_tilt_deg = [&](double gravity_sigma_rad) {
    backend::SwarmMapperConfig config;
    config.gravity_sigma_rad = gravity_sigma_rad;
    config.antennas = {{0, s.arm}, {1, s.arm}};
    backend::SwarmMapper m(config);
    s.feed(m, 0.1);
    double tilt = 0.0;
    for (const auto& e : m.estimates()) {
      if (e.robot != 1) continue;
      EXPECT_TRUE(e.aligned) << m.counters().last_range_alignment;
      for (const auto& T : e.world_T_body)
        tilt = std::max(tilt, std::acos(std::clamp(T.linear()(2, 2), -1.0, 1.0)) * 180.0 / M_PI);
    }
    return tilt;
  };
  // Degrees of the largest tilt of robot 1: 0.2 with the prior; with one of sigma 1000 rad
  // several degrees (5 to 42, depending on the solver's path).
  EXPECT_LT(max_tilt_deg(backend::SwarmMapperConfig{}.gravity_sigma_rad), 0.5);
  EXPECT_GT(max_tilt_deg(1e3), 2.0);  // the prior is what holds it
}
