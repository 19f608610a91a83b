// The simulator's realism (sim/realism.hpp): everything off unless asked for (the bytes are
// held in determinism_test.cpp), the hard preset turns each imperfection on, and each one does what it says: the LiDAR clock offset, the stated extrinsic's error, the
// IMU axis errors, people and vehicles that the LiDAR sees and that block UWB, porous crowns.
#include <gtest/gtest.h>

#include <cmath>

#include "colrio/geometry/so3.hpp"
#include "colrio/sim/imu.hpp"
#include "colrio/sim/lidar.hpp"
#include "colrio/sim/movers.hpp"
#include "colrio/sim/scenario.hpp"
#include "colrio/sim/simulator.hpp"

using namespace colrio::sim;

namespace {

constexpr double kDeg = M_PI / 180.0;

const char* kStreet = R"(name: street
world:
  ground: {extent: [-100, -100, 100, 100]}
  objects:
    - {type: building, position: [30, 20], size: [10, 10, 8]}
    - {type: tree, position: [-20, 15], height: 8, crown_radius: 2.5}
robots:
  - {id: 0, kind: ground, waypoints: [[0, 0], [40, 0], [40, 40]]}
  - {id: 1, kind: ground, waypoints: [[0, 5], [-40, 5], [-40, 40]]}
)";

std::string with(const std::string& realism) { return std::string(kStreet) + "realism: " + realism + "\n"; }

}  // namespace

TEST(Realism, OffUnlessAskedFor) {
  const Scenario plain = parse_scenario(kStreet, "street.yaml");
  EXPECT_EQ(plain.realism.lidar_time_offset, 0.0);
  EXPECT_EQ(plain.realism.foliage_mean_free_path, 0.0);
  EXPECT_TRUE(plain.movers.empty());
  for (const auto& r : plain.robots) {
    EXPECT_TRUE(r.stated_body_T_lidar.isApprox(r.body_T_lidar, 0.0));
    EXPECT_FALSE(r.imu_axis_errors);
    EXPECT_EQ(r.trajectory.vibration.tilt, 0.0);
  }
  for (const auto& p : plain.primitives) EXPECT_EQ(p.mean_free_path, 0.0) << p.name;

}

TEST(Realism, TheHardPresetTurnsEachImperfectionOnAndKeysOverrideIt) {
  const Scenario hard = parse_scenario(with("hard"), "street.yaml");
  const Realism expected = hard_realism();
  EXPECT_EQ(hard.realism.lidar_time_offset, expected.lidar_time_offset);
  EXPECT_GT(hard.realism.lidar_time_offset, 0.0);
  for (const auto& r : hard.robots) {
    // The stated extrinsic is off the true one by exactly the preset's translation and rotation.
    const Eigen::Isometry3d error = r.body_T_lidar.inverse() * r.stated_body_T_lidar;
    EXPECT_NEAR(error.translation().norm(), expected.extrinsic_error_m, 1e-12);
    EXPECT_NEAR(Eigen::AngleAxisd(error.linear()).angle(), expected.extrinsic_error_deg * kDeg, 1e-12);
    ASSERT_TRUE(r.imu_axis_errors);
    const Eigen::Matrix3d off = r.imu_axis_errors->accel - Eigen::Matrix3d::Identity();
    EXPECT_GT(off.diagonal().cwiseAbs().maxCoeff(), 0.0);
    EXPECT_LT(off.diagonal().cwiseAbs().maxCoeff(), 5.0 * expected.imu_scale_error);
    EXPECT_GT(std::fabs(off(0, 1)), 0.0);
    EXPECT_LT(off.cwiseAbs().maxCoeff(), 5.0 * std::max(expected.imu_scale_error, expected.imu_misalignment_deg * kDeg));
    EXPECT_NEAR(r.trajectory.vibration.tilt, expected.ground_tilt_deg * kDeg, 1e-15);
    EXPECT_GT(r.trajectory.vibration.omega.minCoeff(), 2.0 * M_PI * 2.0 - 1e-9);
  }
  // The two robots' imperfections are drawn each their own.
  EXPECT_FALSE(hard.robots[0].stated_body_T_lidar.isApprox(hard.robots[1].stated_body_T_lidar, 1e-9));
  EXPECT_GT(hard.movers.size(), 0u);
  EXPECT_EQ(hard.movers.size(), hard.movers_wanted);
  bool porous_crown = false;
  for (const auto& p : hard.primitives)
    if (p.name.find(".crown") != std::string::npos) porous_crown = p.mean_free_path == expected.foliage_mean_free_path;
  EXPECT_TRUE(porous_crown);

  const Scenario tuned =
      parse_scenario(with("{preset: hard, lidar_time_offset: -0.002, pedestrians_per_ha: 0, vehicles_per_ha: 0}"),
                     "street.yaml");
  EXPECT_DOUBLE_EQ(tuned.realism.lidar_time_offset, -0.002);
  EXPECT_TRUE(tuned.movers.empty());
  EXPECT_EQ(tuned.realism.extrinsic_error_m, expected.extrinsic_error_m);
  const Scenario only = parse_scenario(with("{imu_scale_error: 0.01}"), "street.yaml");
  EXPECT_TRUE(only.robots[0].imu_axis_errors);
  EXPECT_TRUE(only.robots[0].stated_body_T_lidar.isApprox(only.robots[0].body_T_lidar, 0.0));

  // Bad values are named.
  auto error_of = [](const std::string& text) {
    try {
      parse_scenario(text, "bad.yaml");
    } catch (const ScenarioError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error_of(with("harsh")).find("unknown preset 'harsh'"), std::string::npos) << error_of(with("harsh"));
  EXPECT_NE(error_of(with("{lidar_offset: 0.01}")).find("realism.lidar_offset: unknown key"), std::string::npos);
  EXPECT_NE(error_of(with("{extrinsic_error: [0.01]}")).find("realism.extrinsic_error"), std::string::npos);
  EXPECT_NE(error_of(with("{foliage_mean_free_path: -1}")).find("must not be negative"), std::string::npos);
}

TEST(Realism, EachLidarSweepStartsItsClockOffsetAfterItsStamp) {
  const Simulation sim(parse_scenario(with("{lidar_time_offset: 0.005}"), "street.yaml"));
  const Simulation ideal(parse_scenario(kStreet, "street.yaml"));
  colrio::io::LidarFrame late, ideal_frame;
  // Frame 60 (t = 6 s, the robot cruising): the same rays as the ideal sensor's sweep 5 ms later.
  sim.render_frame(0, 60, 1, late);
  EXPECT_DOUBLE_EQ(late.stamp, 6.0);
  Rng rng(1, 0x4C494431, 0, 60);  // frame 60's noise stream (simulator.cpp: "LID1", robot id, frame)
  sim.lidar(0).render(ideal.world(), ideal.trajectory(0), 6.005, rng, ideal_frame);
  ASSERT_EQ(late.cloud.size(), ideal_frame.cloud.size());
  for (std::size_t i = 0; i < late.cloud.size(); ++i) ASSERT_EQ(late.cloud.xyz[i], ideal_frame.cloud.xyz[i]) << i;
  // Its stamp says 6 s: the points were taken from where the sensor was 5 ms later, about 1 cm on.
  const MotionState at_stamp = sim.trajectory(0).state(6.0), actual = sim.trajectory(0).state(6.005);
  EXPECT_GT((actual.position - at_stamp.position).norm(), 0.005);
}

TEST(Realism, ImuAxisErrorsScaleAndMixWhatTheTriadsMeasure) {
  colrio::io::ImuInfo silent;  // no noise, no bias
  silent.gyro_noise_density = silent.accel_noise_density = 0.0;
  silent.gyro_bias_random_walk = silent.accel_bias_random_walk = 0.0;
  ImuAxisErrors errors;
  errors.gyro << 1.003, 0.001, 0.0, -0.002, 0.998, 0.0005, 0.0, 0.0015, 1.001;
  errors.accel << 0.997, 0.0, 0.002, 0.001, 1.002, 0.0, -0.001, 0.0, 1.0;
  MotionState s;
  s.orientation = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized());
  s.acceleration = Eigen::Vector3d(0.5, -0.2, 0.1);
  s.angular_velocity = Eigen::Vector3d(0.2, -0.4, 1.1);
  const auto ideal = ideal_imu(s, 9.8);
  ImuSimulator imu(silent, 9.8, Rng(1), errors);
  const auto m = imu.measure(s);
  EXPECT_TRUE(m.gyro.isApprox(errors.gyro * ideal.gyro, 1e-15));
  EXPECT_TRUE(m.accel.isApprox(errors.accel * ideal.accel, 1e-15));
  EXPECT_GT((m.accel - ideal.accel).norm(), 0.01);  // 0.3 % of gravity is 3 cm/s^2
}

TEST(Realism, MoversAreSeenByTheLidarAndBlockRangesWhereTheyAre) {
  TerrainSpec flat;
  flat.min = {-50, -50};
  flat.max = {50, 50};
  const Terrain terrain(flat);
  MoverSpec walker;
  walker.name = "pedestrian_0";
  walker.from = {5, -10};
  walker.to = {5, 10};
  walker.speed = 1.0;  // at (5, 0) at t = 10 s, at (5, 10) at t = 20 s
  const Movers movers(&terrain, {walker});
  EXPECT_NEAR((movers.at(0, 10.0).pose.translation().head<2>() - Eigen::Vector2d(5, 0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((movers.at(0, 30.0).pose.translation().head<2>() - Eigen::Vector2d(5, 0)).norm(), 0.0, 1e-12);  // on its way back
  EXPECT_NEAR(movers.at(0, 10.0).pose.translation().z() + movers.at(0, 10.0).size.z(), 1.75, 1e-12);  // its top
  // Radios at (0, 0) and (10, 0), 1 m up: blocked while the walker passes between them.
  const Eigen::Vector3d a(0, 0, 1), b(10, 0, 1);
  EXPECT_TRUE(movers.blocked(a, b, 10.0));
  EXPECT_FALSE(movers.blocked(a, b, 5.0));
  EXPECT_FALSE(movers.blocked(a, b, 15.0));

  // A LiDAR at rest at the origin sees it at x = 4.75 (its near face) at t = 10 s, and not at 5 s.
  const World world(terrain, {});
  TrajectorySpec rest;
  rest.waypoints = {{0, 0, 0}, {0.5, 0, 0}};  // facing +x
  rest.rest_before = 1000.0;
  const Trajectory still(rest, &terrain);
  const LidarSimulator lidar(LidarConfig{}, Eigen::Isometry3d(Eigen::Translation3d(0, 0, 0.3)));
  auto points_on_walker = [&](double t) {
    colrio::io::LidarFrame frame;
    Rng rng(2);
    lidar.render(world, still, t, rng, frame, &movers);
    int on = 0;
    for (const auto& p : frame.cloud.xyz)
      if (std::fabs(p.x() - 4.75) < 0.1 && std::fabs(p.y()) < 0.3) ++on;
    return on;
  };
  EXPECT_GT(points_on_walker(10.0), 10);
  EXPECT_EQ(points_on_walker(5.0), 0);
}

TEST(Realism, AMoverKeepsClearOfTheRobotsPathsAndOfTheSolids) {
  const Scenario s = parse_scenario(with("{pedestrians_per_ha: 20, vehicles_per_ha: 4}"), "street.yaml");
  ASSERT_GT(s.movers.size(), 10u);
  const Terrain terrain(s.terrain);
  const World world(terrain, s.primitives);
  const Movers movers(&terrain, s.movers);
  std::vector<Trajectory> paths;
  for (const auto& r : s.robots) paths.emplace_back(r.trajectory, &terrain);
  for (std::size_t i = 0; i < s.movers.size(); ++i)
    for (double t = 0.0; t < 60.0; t += 0.5) {
      const Primitive box = movers.at(i, t);
      const double reach = box.size.head<2>().norm();
      for (const auto& p : world.primitives()) {
        const auto bounds = World::bounds(p);
        const Eigen::AlignedBox2d footprint(bounds.min().head<2>(), bounds.max().head<2>());
        if (bounds.min().z() < box.pose.translation().z() + box.size.z() &&
            bounds.max().z() > box.pose.translation().z() - box.size.z()) {
          ASSERT_GE(footprint.exteriorDistance(Eigen::Vector2d(box.pose.translation().head<2>())), reach - 1e-9)
              << s.movers[i].name << " meets " << p.name;
        }
      }
      for (const auto& path : paths)
        for (double u = path.start_time(); u <= path.end_time(); u += 1.0)
          ASSERT_GT((path.state(u).position.head<2>() - box.pose.translation().head<2>()).norm(),
                    reach + s.realism.movers.clearance - 1e-9)
              << s.movers[i].name;
    }
}

TEST(Realism, APorousCrownReturnsTheRaysThatStopInsideItAndLetsTheRestThrough) {
  TerrainSpec far;
  far.min = {500, 500};
  far.max = {501, 501};
  Primitive crown;
  crown.shape = Shape::Sphere;
  crown.pose.translation() = Eigen::Vector3d(10, 0, 0);
  crown.size = Eigen::Vector3d(3, 1, 1);
  crown.name = "tree.crown";
  crown.mean_free_path = 2.0;
  Primitive wall;  // behind it, so the rays that pass through return from x = 20
  wall.shape = Shape::Box;
  wall.pose.translation() = Eigen::Vector3d(21, 0, 0);
  wall.size = Eigen::Vector3d(1, 100, 100);
  const World world(Terrain(far), {crown, wall});
  TrajectorySpec rest;
  rest.kind = VehicleKind::Aerial;
  rest.waypoints = {{0, 0, 0}, {0.5, 0, 0}};  // facing +x, upright
  rest.rest_before = 1000.0;
  const Trajectory still(rest, nullptr);
  LidarConfig config;
  config.info.range_noise = 0.0;
  config.info.dropout = 0.0;
  const LidarSimulator lidar(config, Eigen::Isometry3d::Identity());
  // Each ray into the crown returns with probability 1 - exp(-chord / mean free path).
  double expected = 0.0, variance = 0.0;
  int inside = 0, behind = 0, at_surface = 0;
  for (int frame_index = 0; frame_index < 20; ++frame_index) {
    colrio::io::LidarFrame frame;
    Rng rng(7, frame_index);
    lidar.render(world, still, 1.0 + 0.1 * frame_index, rng, frame);
    for (int c = 0; c < config.info.columns; ++c)
      for (int r = 0; r < config.info.rings; ++r) {
        const Eigen::Vector3d& d = lidar.direction(r, c);
        const Eigen::Vector3d oc = -crown.pose.translation();
        const double b = oc.dot(d), disc = b * b - (oc.squaredNorm() - 9.0);
        if (b >= 0.0 || disc <= 0.0) continue;  // the crown is not ahead, or the ray misses it
        const double p = 1.0 - std::exp(-2.0 * std::sqrt(disc) / crown.mean_free_path);
        expected += p;
        variance += p * (1.0 - p);
      }
    for (const auto& point : frame.cloud.xyz) {
      const Eigen::Vector3d q = point.cast<double>();
      const double from_centre = (q - crown.pose.translation()).norm();
      if (from_centre < 3.0 - 1e-6) ++inside;
      if (std::fabs(from_centre - 3.0) < 1e-6) ++at_surface;
      if (std::fabs(q.x() - 20.0) < 1e-6 && std::hypot(q.y(), q.z()) < 3.0 * 20.0 / 10.0) ++behind;
    }
  }
  ASSERT_GT(expected, 1000.0);
  EXPECT_NEAR(inside + at_surface, expected, 4.0 * std::sqrt(variance));
  EXPECT_GT(inside, 50 * at_surface);   // returns at depth, not on the surface
  EXPECT_GT(behind, 0);                 // and some rays got through
}
