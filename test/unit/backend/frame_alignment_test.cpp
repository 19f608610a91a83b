// The frame alignment strategies (frame_alignment.hpp) on constructed cases: each decision and its
// reason, and that none of them changes the graph.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "colrio/backend/frame_alignment.hpp"

using namespace colrio::backend;

namespace {

Eigen::Isometry3d at(const Eigen::Vector3d& p, double yaw = 0.0) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = p;
  return T;
}

// Robot 0 (trajectory 0, the world) and robot 1 (not aligned, in its own odometry frame), one
// keyframe a second; each trajectory's odometry starts at its own first pose.
struct Scene {
  SwarmMapperConfig config;
  TrajectoryBook book;
  PoseGraph graph;
  std::vector<MapperRange> ranges;
  std::vector<LoopMeasurement> waiting;
  LoopCloser loops{config};
  MapperCounters counters;

  AlignmentContext context() { return {config, book, graph, ranges, loops, counters}; }
  void add_robot(std::uint16_t robot, int keyframes, const std::function<Eigen::Isometry3d(int)>& truth) {
    Trajectory& t = book.open(robot, 1);
    for (int i = 0; i < keyframes; ++i) {
      const Eigen::Isometry3d odom = truth(0).inverse() * truth(i);
      t.append(static_cast<std::uint32_t>(i), i, odom);
      graph.insert(t.key_at(t.indices.size() - 1), t.aligned ? truth(i) : odom);
    }
  }
  // A loop from trajectory `from`'s keyframe i to `to`'s, claiming `to` sits at `claimed` from `from`.
  void add_loop(int i, const Eigen::Vector3d& claimed, std::size_t from = 0, std::size_t to = 1) {
    waiting.push_back({make_key(from, static_cast<std::uint32_t>(i)), make_key(to, static_cast<std::uint32_t>(i)),
                       at(claimed), Matrix6d::Identity() * 1e6});
  }
  // Ranges measured by robot 1 to robot 0 at every keyframe time.
  void add_ranges(const std::function<double(int)>& distance, int from, int to) {
    for (int i = from; i < to; ++i) {
      MapperRange r;
      r.robot = 1, r.session = 1, r.peer = 0;
      r.stamp = i;
      r.distance = distance(i);
      r.keyframe_index = static_cast<std::uint32_t>(i);
      ranges.push_back(r);
    }
  }
};

const Eigen::Vector3d kOffset(0.0, 5.0, 0.0);  // robot 1 drives robot 0's path, 5 m to its left
Eigen::Isometry3d straight(int i) { return at({1.0 * i, 0.0, 0.0}); }
Eigen::Isometry3d with_turn(int i) { return at(i < 20 ? Eigen::Vector3d(i, 0.0, 0.0) : Eigen::Vector3d(20.0, i - 20.0, 0.0)); }
std::function<Eigen::Isometry3d(int)> beside(const std::function<Eigen::Isometry3d(int)>& path) {
  return [path](int i) { return at(kOffset) * path(i); };
}

Scene two_robots(const std::function<Eigen::Isometry3d(int)>& path, bool ranges) {
  Scene s;
  s.config.ranges = ranges;
  s.add_robot(0, 40, path);
  s.add_robot(1, 40, beside(path));
  return s;
}

}  // namespace

TEST(LoopSetAlignment, OneLoopIsTooFew) {
  Scene s = two_robots(with_turn, false);
  s.add_loop(12, kOffset);
  const AlignmentDecision d = align_by_loop_set(s.book[1], s.waiting, nullptr, s.context());
  EXPECT_EQ(d.reason, AlignmentReason::too_few_loops);
  EXPECT_TRUE(d.accepted_waiting.empty() && d.rejected_waiting.empty());
}

TEST(LoopSetAlignment, ASetAlongOneStretchWaitsWithoutRanges) {
  Scene s = two_robots(straight, false);
  for (const int i : {10, 15, 20, 25}) s.add_loop(i, kOffset);
  const AlignmentDecision d = align_by_loop_set(s.book[1], s.waiting, nullptr, s.context());
  EXPECT_EQ(d.reason, AlignmentReason::along_one_stretch);
  EXPECT_TRUE(d.rejected_waiting.empty());  // kept for a later turn
}

TEST(LoopSetAlignment, ASetAlongOneStretchIsAcceptedWhenTheRangesConfirmIt) {
  Scene s = two_robots(straight, true);
  for (const int i : {10, 15, 20, 25}) s.add_loop(i, kOffset);
  s.add_ranges([](int) { return kOffset.norm(); }, 1, 40);
  const AlignmentDecision d = align_by_loop_set(s.book[1], s.waiting, nullptr, s.context());
  ASSERT_EQ(d.reason, AlignmentReason::accepted) << d.summary;
  EXPECT_NEAR((d.world_T_odom.translation() - kOffset).norm(), 0.0, 1e-6);
}

TEST(LoopSetAlignment, ASetAcrossATurnIsAcceptedAndItsContradictionRejected) {
  Scene s = two_robots(with_turn, false);
  s.add_loop(12, kOffset);
  s.add_loop(28, kOffset);
  s.add_loop(30, kOffset + Eigen::Vector3d(4.0, 0.0, 0.0));  // an alias 4 m along
  const PoseGraph before = s.graph;
  const AlignmentDecision d = align_by_loop_set(s.book[1], s.waiting, nullptr, s.context());
  ASSERT_EQ(d.reason, AlignmentReason::accepted) << d.summary;
  EXPECT_NEAR((d.world_T_odom.translation() - kOffset).norm(), 0.0, 1e-6);
  EXPECT_EQ(d.accepted_waiting, (std::vector<std::size_t>{0, 1}));
  EXPECT_EQ(d.rejected_waiting, (std::vector<std::size_t>{2}));
  EXPECT_EQ(d.loops.size(), 2u);
  for (const auto& [key, pose] : before.poses())  // decided, not applied
    EXPECT_TRUE(s.graph.pose(key).isApprox(pose, 0.0)) << key;
  EXPECT_EQ(s.graph.num_factors(), before.num_factors());
}

TEST(LoopSetAlignment, ASetTheRangesContradictIsVetoedAndItsLoopsRejected) {
  Scene s = two_robots(with_turn, true);
  s.add_loop(12, kOffset);
  s.add_loop(28, kOffset);
  s.add_ranges([](int) { return 15.0; }, 1, 40);  // 10 m longer than the loops say
  const AlignmentDecision d = align_by_loop_set(s.book[1], s.waiting, nullptr, s.context());
  EXPECT_EQ(d.reason, AlignmentReason::vetoed_by_ranges) << d.summary;
  EXPECT_EQ(d.rejected_waiting.size(), 2u);
  EXPECT_NE(d.summary.find("refused"), std::string::npos);
}

TEST(LoopSetAlignment, ANewRootIsAcceptedFromTheLoopsWithItAlone) {
  // Robot 0 alone in the world; robots 1 and 2 (5 m left of robot 1) meet across a turn.
  Scene s = two_robots(with_turn, false);
  s.add_robot(2, 40, [](int i) { return at(2.0 * kOffset) * with_turn(i); });
  s.add_loop(12, kOffset, 1, 2);
  s.add_loop(28, kOffset, 1, 2);
  EXPECT_EQ(align_by_loop_set(s.book[2], s.waiting, nullptr, s.context()).reason, AlignmentReason::too_few_loops);
  const AlignmentDecision d = align_by_loop_set(s.book[2], s.waiting, &s.book[1], s.context());
  ASSERT_EQ(d.reason, AlignmentReason::accepted) << d.summary;
  EXPECT_EQ(d.new_root, &s.book[1]);
  EXPECT_NEAR((d.world_T_odom.translation() - kOffset).norm(), 0.0, 1e-6);  // in robot 1's odometry frame
  EXPECT_NE(d.summary.find("the world moves to robot 1"), std::string::npos) << d.summary;
}

namespace {

// Robot 0 on a circle of 10 m (the world); robot 1 on one of 8 m about (15, 5), turning the other
// way, its odometry frame its own start: ranges between them fix its frame.
Eigen::Isometry3d on_circle(int robot, double t) {
  const Eigen::Vector2d centre = robot == 0 ? Eigen::Vector2d(0.0, 0.0) : Eigen::Vector2d(15.0, 5.0);
  const double radius = robot == 0 ? 10.0 : 8.0, rate = robot == 0 ? 0.1 : -0.12, a = rate * t;
  return at({centre.x() + radius * std::cos(a), centre.y() + radius * std::sin(a), 0.0},
            a + (rate > 0 ? M_PI / 2 : -M_PI / 2));
}

Scene two_circles() {
  Scene s;
  s.add_robot(0, 40, [](int i) { return on_circle(0, i); });
  s.add_robot(1, 40, [](int i) { return on_circle(1, i); });
  return s;
}

// Exact ranges at 9 Hz between keyframes, the two radios taking turns, each with its measuring
// robot's pose as an offset from its last keyframe (as robots send them), kept as pose samples.
void add_circle_ranges(Scene& s) {
  for (int k = 0; k + 1 < 40; ++k)
    for (int j = 0; j < 9; ++j) {
      const double t = k + 0.06 + 0.1 * j;
      MapperRange r;
      r.robot = static_cast<std::uint16_t>(j % 2), r.session = 1, r.peer = static_cast<std::uint16_t>(1 - j % 2);
      r.stamp = t;
      r.distance = (on_circle(0, t).translation() - on_circle(1, t).translation()).norm();
      r.keyframe_index = static_cast<std::uint32_t>(k);
      r.keyframe_T_body = on_circle(r.robot, k).inverse() * on_circle(r.robot, t);
      ASSERT_TRUE(s.book.add_sample(r));
      s.ranges.push_back(r);
    }
}

}  // namespace

TEST(RangeOnlyAlignment, NoRangesAreTooFew) {
  Scene s = two_circles();
  const AlignmentDecision d = align_by_ranges(s.book[1], s.context());
  EXPECT_EQ(d.strategy, AlignmentStrategy::ranges);
  EXPECT_EQ(d.reason, AlignmentReason::too_few_ranges);
}

TEST(RangeOnlyAlignment, RangesFromAroundFixTheFrameAndAreNotRetriedUntilTheyGrow) {
  Scene s = two_circles();
  add_circle_ranges(s);
  const AlignmentDecision d = align_by_ranges(s.book[1], s.context());
  ASSERT_EQ(d.reason, AlignmentReason::accepted) << d.summary;
  const Eigen::Isometry3d truth = on_circle(1, 0.0);  // robot 1's odometry frame in the world
  EXPECT_LT((d.world_T_odom.translation() - truth.translation()).norm(), 1e-3);
  EXPECT_EQ(s.book[1].ranges_at_last_range_alignment, s.ranges.size());
  EXPECT_EQ(align_by_ranges(s.book[1], s.context()).reason, AlignmentReason::not_due);
}

TEST(RangeOnlyAlignment, OnlySettledRobotsAreReferences) {
  Scene s = two_circles();
  add_circle_ranges(s);
  s.book[0].joined_this_update = true;  // robot 0 just joined: not solved with its factors yet
  EXPECT_EQ(align_by_ranges(s.book[1], s.context()).reason, AlignmentReason::too_few_ranges);
}

TEST(GuidedLoopAlignment, ASingularFitGivesNoSeed) {
  Scene s = two_circles();
  RangeAlignment fit;
  fit.covariance = Eigen::Matrix4d::Constant(std::nan(""));
  const AlignmentDecision d = align_by_guided_loops(s.book[1], fit, s.context());
  EXPECT_EQ(d.strategy, AlignmentStrategy::range_guided_loops);
  EXPECT_EQ(d.reason, AlignmentReason::ranges_not_conclusive);
}

TEST(GuidedLoopAlignment, ASeedFarFromEverySettledKeyframeVerifiesNothing) {
  Scene s = two_circles();
  RangeAlignment fit;
  fit.xyz_yaw = Eigen::Vector4d(500.0, 0.0, 0.0, 0.0);  // puts robot 1 half a kilometre away
  fit.covariance = Eigen::Matrix4d::Identity();
  const AlignmentDecision d = align_by_guided_loops(s.book[1], fit, s.context());
  EXPECT_EQ(d.reason, AlignmentReason::near_no_settled_keyframe);
  EXPECT_EQ(s.counters.verified, 0u);
  ASSERT_FALSE(d.log.empty());
  EXPECT_NE(d.log.back().find("near no settled keyframe"), std::string::npos) << d.log.back();
}
