#pragma once
// Terrain and paths shared by the simulator, IMU and odometry tests: a hilly ground with slopes,
// bumps and waves, a ground-vehicle loop over it and a drone path with height changes.
#include "colrio/sim/trajectory.hpp"

namespace colrio::test {

inline sim::TerrainSpec hilly_terrain() {
  sim::TerrainSpec t;
  t.min = {-100, -100};
  t.max = {100, 100};
  t.slope = {0.01, -0.02};
  t.bumps = {{{10, 5}, 0.8, 8.0}, {{-5, 12}, -0.5, 6.0}};
  t.waves = {{0.1, 17.0, 0.4, 0.3}};
  return t;
}

inline sim::TrajectorySpec ground_path() {
  sim::TrajectorySpec s;
  s.kind = sim::VehicleKind::Ground;
  s.waypoints = {{0, 0, 0}, {8, 2, 0}, {14, 9, 0}, {10, 16, 0}, {2, 14, 0}, {-4, 6, 0}};
  s.speed = 1.6;
  s.rest_before = 1.0;
  s.ramp = 2.0;
  return s;
}

inline sim::TrajectorySpec aerial_path() {
  sim::TrajectorySpec s;
  s.kind = sim::VehicleKind::Aerial;
  s.waypoints = {{0, 0, 2}, {10, 3, 4}, {16, 12, 3}, {8, 20, 6}, {-2, 14, 3}};
  s.speed = 2.5;
  s.rest_before = 1.0;
  s.ramp = 2.0;
  return s;
}

}  // namespace colrio::test
