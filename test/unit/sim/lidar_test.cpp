// LiDAR: returns lie on the surfaces they hit, in the LiDAR frame at their own firing time.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "colrio/geometry/so3.hpp"
#include "colrio/sim/lidar.hpp"

using namespace colrio::sim;

namespace {

// A wall whose face is the plane x = 12 (a thick box from x = 12 to 14), no ground in view.
World wall_world() {
  TerrainSpec t;
  t.min = {500, 500};
  t.max = {501, 501};
  Primitive wall;
  wall.shape = Shape::Box;
  wall.pose.translation() = Eigen::Vector3d(13, 0, 0);
  wall.size = Eigen::Vector3d(1, 200, 200);
  wall.reflectance = 0.6;
  wall.name = "wall";
  return World(Terrain(t), {wall});
}

}  // namespace

TEST(Lidar, PointsLieOnTheirPlaneAtTheirFiringTime) {
  const World world = wall_world();
  TrajectorySpec spec;
  spec.kind = VehicleKind::Aerial;
  spec.waypoints = {{0, -6, 1}, {3, 0, 1.5}, {0, 6, 2}};
  spec.speed = 3.0;  // fast, turning and tilting: motion distortion matters
  spec.rest_before = 0.0;
  spec.ramp = 0.5;
  const Trajectory traj(spec, nullptr);
  LidarConfig config;  // VLP-16 defaults
  Eigen::Isometry3d body_T_lidar = Eigen::Isometry3d::Identity();
  body_T_lidar.translation() = Eigen::Vector3d(0.1, 0.0, 0.2);
  body_T_lidar.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const LidarSimulator lidar(config, body_T_lidar);
  Rng rng(3);
  colrio::io::LidarFrame frame;
  lidar.render(world, traj, 2.0, rng, frame);

  ASSERT_GT(frame.cloud.size(), 2000u);
  ASSERT_TRUE(frame.cloud.consistent());
  EXPECT_DOUBLE_EQ(frame.stamp, 2.0);
  EXPECT_DOUBLE_EQ(frame.duration, 0.1);
  double sum2 = 0.0, worst = 0.0, worst_static = 0.0;
  for (std::size_t i = 0; i < frame.cloud.size(); ++i) {
    const MotionState s = traj.state(frame.stamp + frame.cloud.time[i]);
    const Eigen::Isometry3d world_T_lidar = colrio::geometry::make_pose(s.orientation, s.position) * body_T_lidar;
    const Eigen::Vector3d p = world_T_lidar * frame.cloud.xyz[i].cast<double>();
    // Range error along the ray to the plane x = 12.
    const Eigen::Vector3d o = world_T_lidar.translation(), dir = (p - o).normalized();
    const double residual = (p - o).norm() - (12.0 - o.x()) / dir.x();
    sum2 += residual * residual;
    worst = std::max(worst, std::fabs(p.x() - 12.0));
    // With the pose of the sweep start instead, the points would miss the plane: motion is real.
    const MotionState s0 = traj.state(frame.stamp);
    const Eigen::Vector3d q = (colrio::geometry::make_pose(s0.orientation, s0.position) * body_T_lidar) *
                              frame.cloud.xyz[i].cast<double>();
    worst_static = std::max(worst_static, std::fabs(q.x() - 12.0));
    EXPECT_LT(frame.cloud.ring[i], 16);
    EXPECT_GE(frame.cloud.intensity[i], 0.0f);
    EXPECT_LE(frame.cloud.intensity[i], 255.0f);
  }
  const double rms = std::sqrt(sum2 / frame.cloud.size());
  EXPECT_NEAR(rms, config.info.range_noise, 0.003);
  EXPECT_LT(worst, 6.0 * config.info.range_noise);
  EXPECT_GT(worst_static, 0.15);

  // Every return lies exactly along the beam of its (ring, column), and its time says which
  // column fired it.
  const double column_period = 0.1 / config.info.columns;
  for (std::size_t i = 0; i < frame.cloud.size(); ++i) {
    const int ring = frame.cloud.ring[i];
    const int column = static_cast<int>((frame.cloud.time[i] - ring * config.firing_interval) / column_period + 0.5);
    ASSERT_LT(column, config.info.columns);
    const Eigen::Vector3d d = frame.cloud.xyz[i].cast<double>().normalized();
    EXPECT_GT(d.dot(lidar.direction(ring, column)), 1.0 - 1e-9) << i;
  }
}

TEST(Lidar, FlatGroundAllAroundAndTimesSpanOneSweep) {
  TerrainSpec t;  // the plane z = 0
  t.min = {-200, -200};
  t.max = {200, 200};
  const World world(Terrain(t), {});
  TrajectorySpec spec;
  spec.waypoints = {{0, 0, 0}, {20, 5, 0}};
  spec.ride_height = 0.8;
  const Terrain& terrain = world.terrain();
  const Trajectory traj(spec, &terrain);
  const LidarSimulator lidar(LidarConfig{}, Eigen::Isometry3d::Identity());
  Rng rng(11);
  colrio::io::LidarFrame frame;
  lidar.render(world, traj, 5.0, rng, frame);
  // The 8 downward rings reach the ground within 100 m: 8 x 1800 rays, 2% dropped.
  EXPECT_NEAR(frame.cloud.size() / (8.0 * 1800.0), 0.98, 0.01);
  double sum2 = 0.0;
  for (std::size_t i = 0; i < frame.cloud.size(); ++i) {
    EXPECT_LT(frame.cloud.ring[i], 8);
    const MotionState s = traj.state(frame.stamp + frame.cloud.time[i]);
    const Eigen::Vector3d p = s.orientation * frame.cloud.xyz[i].cast<double>() + s.position;
    const Eigen::Vector3d ray = (p - s.position).normalized();
    const double along = p.z() / ray.z();  // range error along the ray
    sum2 += along * along;
  }
  EXPECT_NEAR(std::sqrt(sum2 / frame.cloud.size()), 0.03, 0.003);
  const auto [lo, hi] = std::minmax_element(frame.cloud.time.begin(), frame.cloud.time.end());
  EXPECT_GE(*lo, 0.0f);
  EXPECT_LT(*lo, 0.001f);
  EXPECT_GT(*hi, 0.0995f);
  EXPECT_LT(*hi, 0.1f);
}

TEST(Lidar, RingsAndDropouts) {
  const World world = wall_world();
  TrajectorySpec spec;
  spec.kind = VehicleKind::Aerial;
  spec.waypoints = {{0, -1, 1}, {0, 1, 1}};
  const Trajectory traj(spec, nullptr);
  LidarConfig config;
  config.info.range_noise = 0.0;
  const LidarSimulator lidar(config, Eigen::Isometry3d::Identity());
  // Ring r looks at elevation -15 + 2 r degrees.
  for (int r = 0; r < 16; ++r) {
    const Eigen::Vector3d d = lidar.direction(r, 0);
    EXPECT_NEAR(std::asin(d.z()) * 180.0 / M_PI, -15.0 + 2.0 * r, 1e-9);
  }
  Rng rng(5);
  colrio::io::LidarFrame frame;
  lidar.render(world, traj, 0.0, rng, frame);
  // The wall fills about half of the horizontal field of view; 2% of those returns are dropped.
  std::size_t facing = 0;
  for (int c = 0; c < 1800; ++c)
    for (int r = 0; r < 16; ++r)
      if (const MotionState s = traj.state(c * 0.1 / 1800); world.cast(s.position, s.orientation * lidar.direction(r, c), 100.0))
        ++facing;
  const double kept = static_cast<double>(frame.cloud.size()) / facing;
  EXPECT_NEAR(kept, 0.98, 0.01);
}
