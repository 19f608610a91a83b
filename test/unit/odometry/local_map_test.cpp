// The local map keeps each point's plane normal in place of its covariance: what it hands to the
// registration is the covariance the points got when their keyframe joined, turned with the
// keyframe's pose.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "colrio/lidar/voxel_grid.hpp"
#include "colrio/odometry/local_map.hpp"
#include "colrio/registration/covariance.hpp"
#include "colrio/registration/kdtree.hpp"

using namespace colrio;

namespace {

// Two walls and a floor, points every 0.25 to 0.41 m.
geometry::PointCloud room() {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> jitter(-0.02f, 0.02f);
  geometry::PointCloud c;
  for (float a = -5.0f; a <= 5.0f; a += 0.41f)
    for (float b = 0.0f; b <= 3.0f; b += 0.41f) {
      c.xyz.emplace_back(a, 4.0f + jitter(rng), b);        // a wall facing y
      c.xyz.emplace_back(6.0f + jitter(rng), a, b);        // a wall facing x
      c.xyz.emplace_back(a, 0.6f * b, -1.0f + jitter(rng));  // the floor
    }
  c.intensity.assign(c.xyz.size(), 50.0f);
  return c;
}

Eigen::Isometry3d pose(double yaw, const Eigen::Vector3d& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = t;
  return T;
}

}  // namespace

TEST(LocalMap, HandsTheRegistrationTheCovariancesItsPointsJoinedWith) {
  odometry::LocalMapConfig config;
  odometry::LocalMap map(config);
  registration::Gicp gicp;
  const geometry::PointCloud cloud = room();
  const Eigen::Isometry3d first = pose(0.3, {1.0, 2.0, 0.5});
  map.add_keyframe(0, cloud, first, gicp);
  map.rebuild(0);
  const registration::GicpCloud target = map.target().cloud();  // a copy: the next rebuild replaces it

  // The covariances the points got from their neighbours among the keyframe's own points (the map
  // was empty), in the world: what the map held as matrices before it held normals.
  geometry::PointCloud downsampled;
  lidar::VoxelGrid(config.voxel_size).filter(cloud, downsampled);
  std::vector<Eigen::Vector3f> world;
  for (const auto& p : downsampled.xyz) world.push_back(first.cast<float>() * p);
  registration::KdTree tree;
  tree.build(world);
  std::vector<Eigen::Matrix3d> expected;
  registration::estimate_covariances(target.points, world, tree, config.covariance_neighbours, gicp.thread_pool(),
                                     expected);
  ASSERT_GT(target.points.size(), 200u);
  for (std::size_t i = 0; i < target.points.size(); ++i)
    EXPECT_LT((target.covariances[i] - expected[i]).cwiseAbs().maxCoeff(), 1e-5) << i;  // a float normal

  // A new pose turns them: R C R^T, with R the change of orientation.
  const Eigen::Isometry3d moved = pose(-0.9, {-3.0, 0.5, 1.0});
  ASSERT_TRUE(map.update_pose(0, moved));
  map.rebuild(0);
  const Eigen::Matrix3d R = moved.linear() * first.linear().transpose();
  const auto& turned = map.target().cloud();
  // The voxels are the world's: in either placement a few points share one and only one stays.
  ASSERT_GT(turned.points.size(), target.points.size() * 8 / 10);
  const Eigen::Isometry3f back = (first * moved.inverse()).cast<float>();
  double worst = 0.0;
  std::size_t matched = 0;
  for (std::size_t k = 0; k < turned.points.size(); ++k) {
    const Eigen::Vector3f p = back * turned.points[k];  // where it was before the move
    std::size_t i = 0;
    float best = 1e30f;
    for (std::size_t j = 0; j < target.points.size(); ++j)
      if ((target.points[j] - p).squaredNorm() < best) best = (target.points[j] - p).squaredNorm(), i = j;
    if (best > 1e-8f) continue;  // a point the first placement's voxels had left out
    ++matched;
    worst = std::max(worst, (turned.covariances[k] - R * expected[i] * R.transpose()).cwiseAbs().maxCoeff());
  }
  EXPECT_GT(matched, turned.points.size() * 8 / 10);
  EXPECT_LT(worst, 1e-5);
}

TEST(LocalMap, TooFewPointsForAPlaneKeepTheIdentity) {
  odometry::LocalMap map;
  registration::Gicp gicp;
  geometry::PointCloud three;
  three.xyz = {{0.0f, 0.0f, 0.0f}, {2.0f, 0.0f, 0.0f}, {0.0f, 2.0f, 0.0f}};
  map.add_keyframe(7, three, pose(0.4, {1.0, 1.0, 1.0}), gicp);
  map.rebuild(7);
  ASSERT_EQ(map.target().cloud().covariances.size(), 3u);
  for (const auto& c : map.target().cloud().covariances) EXPECT_TRUE(c.isIdentity(1e-12)) << c;
}

// Keyframes no rebuild has merged for resident_rebuilds rebuilds go to disk, and a revisit brings
// them back: the map then is the one all-in-memory gives, point for point.
TEST(LocalMap, KeyframesLeftBehindGoToDiskAndARevisitBringsThemBack) {
  odometry::LocalMapConfig kept, spilled;
  kept.resident_rebuilds = 0;
  spilled.resident_rebuilds = 5;
  odometry::LocalMap all(kept), some(spilled);
  registration::Gicp gicp;
  const geometry::PointCloud cloud = room();
  std::size_t most_on_disk = 0;
  // 40 keyframes 2 m apart along x (the radius keeps 12 of the older ones near), then back at the start.
  for (std::uint64_t id = 0; id <= 40; ++id) {
    const Eigen::Isometry3d T = pose(0.0, {id < 40 ? 2.0 * id : 0.5, 0.0, 0.0});
    for (odometry::LocalMap* map : {&all, &some}) {
      map->add_keyframe(id, cloud, T, gicp);
      map->rebuild(id);
    }
    ASSERT_EQ(all.target().cloud().points, some.target().cloud().points) << "keyframe " << id;
    ASSERT_EQ(all.target().cloud().intensity, some.target().cloud().intensity);
    ASSERT_EQ(all.target_keyframes(), some.target_keyframes());
    for (std::size_t i = 0; i < all.target().cloud().covariances.size(); ++i)
      ASSERT_EQ(all.target().cloud().covariances[i], some.target().cloud().covariances[i]) << i;
    if (id < 40) most_on_disk = std::max(most_on_disk, some.on_disk());
  }
  EXPECT_EQ(all.on_disk(), 0u);
  EXPECT_GE(most_on_disk, 15u) << "the keyframes 25 m and more behind";
  EXPECT_GE(some.reloaded(), 10u) << "the revisit at keyframe 40 brings the first ones back";
  EXPECT_LT(some.on_disk(), most_on_disk);
}

// A correction from the server moves the trail of newest keyframes: the rebuilt map is the one
// made from the moved poses, point for point, and the trail stops where a revisit's keyframes begin.
TEST(LocalMap, MovedKeyframesRebuildTheMapOfTheMovedPoses) {
  odometry::LocalMapConfig config;
  config.recent_keyframes = 3;
  config.radius = 2.0;  // keyframe 0 is near the newest ones: a revisit
  registration::Gicp gicp;
  const geometry::PointCloud cloud = room();
  std::vector<Eigen::Isometry3d> poses;
  for (int k = 0; k < 8; ++k) poses.push_back(pose(0.1 * k, {k < 5 ? 3.0 * k : 3.0 * (8 - k) - 1.5, 0.0, 0.0}));
  odometry::LocalMap map(config);
  for (std::uint64_t k = 0; k < 8; ++k) map.add_keyframe(k, cloud, poses[k], gicp);
  map.rebuild(7);
  EXPECT_EQ(map.trail_start(), 5u) << "keyframes 5 to 7, then a revisit of keyframe 0";
  ASSERT_TRUE(map.pose(6));
  EXPECT_TRUE(map.pose(6)->isApprox(poses[6]));
  EXPECT_FALSE(map.pose(99));

  Eigen::Isometry3d shift = Eigen::Isometry3d::Identity();
  shift.linear() = Eigen::AngleAxisd(0.02, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  shift.translation() = Eigen::Vector3d(0.3, -0.2, 0.05);
  EXPECT_EQ(map.move_keyframes(map.trail_start(), shift), 3u);
  map.rebuild(7);

  // The same keyframes added at the moved poses (covariances come from the map each joined, so
  // they are added in the same order, each where the moved map has it).
  odometry::LocalMap expected(config);
  for (std::uint64_t k = 0; k < 8; ++k) expected.add_keyframe(k, cloud, k >= 5 ? shift * poses[k] : poses[k], gicp);
  expected.rebuild(7);
  const auto& a = map.target().cloud();
  const auto& b = expected.target().cloud();
  ASSERT_EQ(a.points.size(), b.points.size());
  double largest = 0.0;
  for (std::size_t i = 0; i < a.points.size(); ++i) largest = std::max(largest, double((a.points[i] - b.points[i]).norm()));
  EXPECT_LT(largest, 1e-4);
  EXPECT_EQ(map.target_keyframes(), expected.target_keyframes());
}
