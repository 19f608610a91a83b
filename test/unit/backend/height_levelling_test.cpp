// Height groups (height_levelling.hpp): the first loop between two groups moves one of them
// vertically onto it, only when it agrees with the estimate in every other direction, and never
// the world root's group.
#include <gtest/gtest.h>

#include "colrio/backend/height_levelling.hpp"

using namespace colrio::backend;

namespace {

Eigen::Isometry3d at(double x, double y, double z, double yaw = 0.0) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

// Trajectory 0 is the world root; each trajectory drives along x at its own y, `keyframes` poses,
// inserted in the graph `height_error` above its true height 0 (all aligned).
struct Scene {
  SwarmMapperConfig config;
  TrajectoryBook book;
  PoseGraph graph;

  Trajectory& add(std::uint16_t robot, double y, int keyframes, double height_error) {
    Trajectory& t = book.open(robot, 1);
    t.aligned = true;
    for (int i = 0; i < keyframes; ++i) {
      t.append(static_cast<std::uint32_t>(i), i, at(i, 0.0, 0.0));
      graph.insert(t.key_at(t.indices.size() - 1), at(i, y, height_error));
    }
    return t;
  }
  /// The true relative pose from trajectory a's keyframe i to b's keyframe j, moved by `error`.
  LoopMeasurement loop(std::size_t a, std::uint32_t i, std::size_t b, std::uint32_t j, double ya, double yb,
                       const Eigen::Isometry3d& error = Eigen::Isometry3d::Identity()) const {
    return {make_key(a, i), make_key(b, j), at(i, ya, 0.0).inverse() * at(j, yb, 0.0) * error, Matrix6d::Identity() * 1e4};
  }
  double z(std::size_t trajectory, std::uint32_t i) const { return graph.pose(make_key(trajectory, i)).translation().z(); }
};

}  // namespace

TEST(HeightLevelling, AJoinedRobotStartsItsOwnGroupAndJoinsThoseItWasMeasuredAgainst) {
  Scene s;
  Trajectory& root = s.add(0, 0.0, 5, 0.0);
  Trajectory& measured = s.add(1, 10.0, 5, 0.0);
  Trajectory& assumed = s.add(2, 20.0, 5, 0.0);
  assign_height_group(measured, {root.id}, s.book);
  assign_height_group(assumed, {}, s.book);
  EXPECT_EQ(measured.height_group, root.height_group);
  EXPECT_NE(assumed.height_group, root.height_group);
  // Measured against a robot of another group: the two groups become one.
  Trajectory& bridge = s.add(3, 30.0, 5, 0.0);
  assign_height_group(bridge, {measured.id, assumed.id}, s.book);
  EXPECT_EQ(root.height_group, assumed.height_group);
  EXPECT_EQ(bridge.height_group, root.height_group);
}

TEST(HeightLevelling, TheFirstLoopMovesTheGroupWithoutTheRootOntoItAndMergesThem) {
  Scene s;
  s.add(0, 0.0, 10, 0.0);
  Trajectory& assumed = s.add(1, 3.0, 40, 4.0);  // more keyframes than the root's, 4 m too high
  assign_height_group(assumed, {}, s.book);
  const auto levelled = level_heights(s.loop(0, 5, 1, 6, 0.0, 3.0), /*world_root=*/0, s.config, s.book, s.graph);
  ASSERT_TRUE(levelled);
  EXPECT_NEAR(levelled->shift_m, -4.0, 1e-9) << levelled->summary;
  for (std::uint32_t i = 0; i < 40; ++i) EXPECT_NEAR(s.z(1, i), 0.0, 1e-9);
  for (std::uint32_t i = 0; i < 10; ++i) EXPECT_EQ(s.z(0, i), 0.0);
  EXPECT_EQ(s.book[0].height_group, s.book[1].height_group);
  // The groups share their heights now: a second loop has nothing to level.
  EXPECT_FALSE(level_heights(s.loop(0, 7, 1, 8, 0.0, 3.0), 0, s.config, s.book, s.graph));
}

TEST(HeightLevelling, WithoutTheRootTheGroupWithFewerKeyframesMoves) {
  Scene s;
  s.add(0, 0.0, 5, 0.0);
  Trajectory& big = s.add(1, 3.0, 30, 1.0);
  Trajectory& small = s.add(2, 6.0, 10, -2.0);
  assign_height_group(big, {}, s.book);
  assign_height_group(small, {}, s.book);
  // From the big group's keyframe to the small one's, as the loop's `a` and `b` ends both ways.
  const auto levelled = level_heights(s.loop(1, 4, 2, 4, 3.0, 6.0), 0, s.config, s.book, s.graph);
  ASSERT_TRUE(levelled);
  EXPECT_NEAR(levelled->shift_m, 3.0, 1e-9);
  EXPECT_NEAR(s.z(2, 0), 1.0, 1e-9);
  EXPECT_NEAR(s.z(1, 0), 1.0, 1e-9);
  EXPECT_NE(s.book[0].height_group, s.book[1].height_group);
  EXPECT_EQ(s.book[1].height_group, s.book[2].height_group);
}

TEST(HeightLevelling, ALoopThatDisagreesElsewhereMovesNothing) {
  Scene s;
  s.add(0, 0.0, 10, 0.0);
  Trajectory& assumed = s.add(1, 3.0, 10, 4.0);
  assign_height_group(assumed, {}, s.book);
  const PoseGraph before = s.graph;
  // Off by 5 m along the path (repeated structure), and by 0.1 rad of yaw.
  for (const Eigen::Isometry3d& error : {at(5.0, 0.0, 0.0), at(0.0, 0.0, 0.0, 0.1)}) {
    const auto levelled = level_heights(s.loop(0, 5, 1, 5, 0.0, 3.0, error), 0, s.config, s.book, s.graph);
    ASSERT_TRUE(levelled);
    EXPECT_EQ(levelled->shift_m, 0.0);
    EXPECT_NE(levelled->summary.find("outside the gate"), std::string::npos) << levelled->summary;
    EXPECT_NE(s.book[0].height_group, s.book[1].height_group);
    for (std::uint32_t i = 0; i < 10; ++i) EXPECT_EQ(s.z(1, i), before.pose(make_key(1, i)).translation().z());
  }
}

TEST(HeightLevelling, UnalignedOrOneGroupIsNoMatter) {
  Scene s;
  s.add(0, 0.0, 10, 0.0);
  Trajectory& other = s.add(1, 3.0, 10, 4.0);
  other.aligned = false;
  EXPECT_FALSE(level_heights(s.loop(0, 5, 1, 5, 0.0, 3.0), 0, s.config, s.book, s.graph));
  other.aligned = true;
  assign_height_group(other, {0}, s.book);
  EXPECT_FALSE(level_heights(s.loop(0, 5, 1, 5, 0.0, 3.0), 0, s.config, s.book, s.graph));
  EXPECT_EQ(s.z(1, 0), 4.0);
}
