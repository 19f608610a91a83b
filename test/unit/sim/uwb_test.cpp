// UWB: in tunnel3 and ugv3_campus some ranges are NLOS, and every NLOS range has an occluded true
// antenna-to-antenna segment (and every LOS range a clear one).
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "colrio/sim/scenario.hpp"
#include "colrio/sim/simulator.hpp"
#include "colrio/sim/uwb.hpp"

using namespace colrio::sim;

namespace {

struct Counts {
  int los = 0, nlos = 0;
};

Counts check_ranges(const std::string& scenario, double t0, double t1) {
  const Simulation sim(load_scenario(std::string(COLRIO_SOURCE_DIR) + "/deploy/scenarios/" + scenario + ".yaml"));
  std::vector<UwbRadio> radios;
  std::map<std::uint32_t, std::size_t> index;
  for (std::size_t i = 0; i < sim.robot_count(); ++i) {
    radios.push_back({sim.scenario().robots[i].id, &sim.trajectory(i), sim.scenario().robots[i].antenna});
    index[sim.scenario().robots[i].id] = i;
  }
  const UwbSimulator uwb(sim.scenario().uwb, sim.world(), radios, 1);
  Counts counts;
  double nlos_error = 0.0, los_error = 0.0;
  float nlos_quality = 0.0f, los_quality = 0.0f;
  uwb.run(t0, t1, [&](const UwbMeasurement& m) {
    const auto& a = radios[m.measurer];
    const auto& b = radios[index.at(m.range.peer)];
    const MotionState sa = a.trajectory->state(m.range.t), sb = b.trajectory->state(m.range.t);
    const Eigen::Vector3d pa = sa.position + sa.orientation * a.antenna;
    const Eigen::Vector3d pb = sb.position + sb.orientation * b.antenna;
    // Occlusion checked from both ends: the segment, not a ray, is what matters.
    const bool occluded = sim.world().blocked(pa, pb) && sim.world().blocked(pb, pa);
    const bool clear = !sim.world().blocked(pa, pb) && !sim.world().blocked(pb, pa);
    const double error = m.range.range - (pa - pb).norm();
    if (m.range.true_los) {
      EXPECT_TRUE(clear) << scenario << " LOS range at t=" << m.range.t << " has a blocked segment";
      ++counts.los;
      los_error += error;
      los_quality += m.range.quality;
    } else {
      EXPECT_TRUE(occluded) << scenario << " NLOS range at t=" << m.range.t << " has a clear segment";
      EXPECT_GT(error, 0.3 - 0.1 - 4 * 0.3);
      ++counts.nlos;
      nlos_error += error;
      nlos_quality += m.range.quality;
    }
    EXPECT_LE((pa - pb).norm(), sim.scenario().uwb.info.max_range);
  });
  if (counts.nlos > 0 && counts.los > 0) {
    // NLOS ranges read long (mean excess 1.15 m) and report lower quality.
    EXPECT_GT(nlos_error / counts.nlos, los_error / counts.los + 0.7);
    EXPECT_LT(nlos_quality / counts.nlos, los_quality / counts.los - 0.3f);
  }
  return counts;
}

}  // namespace

TEST(Uwb, TunnelHasOccludedRanges) {
  const Counts c = check_ranges("tunnel3", 0.0, 20.0);
  EXPECT_GT(c.nlos, 50);  // robot 2 starts in the other leg
  EXPECT_GT(c.los, 50);
}

TEST(Uwb, CampusHasOccludedRanges) {
  const Counts c = check_ranges("ugv3_campus", 0.0, 30.0);
  EXPECT_GT(c.nlos, 20);
  EXPECT_GT(c.los, 20);
}

TEST(Uwb, RatePerPairAndDropouts) {
  // Two radios in open space, 10 m apart: 20 Hz per pair, about 3% lost, noise sigma 0.10 m.
  TerrainSpec t;
  t.min = {-50, -50};
  t.max = {50, 50};
  const World world(Terrain(t), {});
  TrajectorySpec spec;
  spec.waypoints = {{0, 0, 0}, {0.5, 0, 0}};
  spec.rest_before = 1000;
  const Trajectory a(spec, &world.terrain());
  spec.waypoints = {{10, 0, 0}, {10.5, 0, 0}};
  const Trajectory b(spec, &world.terrain());
  UwbConfig config;
  const UwbSimulator uwb(config, world, {{0, &a, Eigen::Vector3d(0, 0, 1)}, {1, &b, Eigen::Vector3d(0, 0, 1)}}, 9);
  int n = 0, by_first = 0;
  double sum = 0.0, sum2 = 0.0;
  uwb.run(0.0, 100.0, [&](const UwbMeasurement& m) {
    ++n;
    by_first += m.measurer == 0;
    EXPECT_TRUE(m.range.true_los);
    sum += m.range.range;
    sum2 += m.range.range * m.range.range;
  });
  EXPECT_NEAR(n / 2000.0, 0.97, 0.015);
  EXPECT_NEAR(by_first, n / 2, n / 10);  // the radios take turns measuring
  const double mean = sum / n, sigma = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, 10.0, config.pair_bias + 0.01);
  EXPECT_NEAR(sigma, config.info.noise, 0.01);
}
