// UWB: in tunnel3 and ugv3_campus some ranges are NLOS, and every NLOS range has an occluded true
// antenna-to-antenna segment (and every LOS range a clear one).
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <vector>

#include "colrio/sim/scenario.hpp"
#include "colrio/sim/simulator.hpp"
#include "colrio/sim/uwb.hpp"

using namespace colrio::sim;
namespace io = colrio::io;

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
  double nlos_gap = 0.0, los_gap = 0.0;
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
      EXPECT_TRUE(m.range.signal);
      if (m.range.signal) los_gap += m.range.signal->gap_db();
    } else {
      EXPECT_TRUE(occluded) << scenario << " NLOS range at t=" << m.range.t << " has a clear segment";
      EXPECT_GT(error, 0.3 - 0.1 - 4 * 0.3);
      ++counts.nlos;
      nlos_error += error;
      EXPECT_TRUE(m.range.signal);
      if (m.range.signal) nlos_gap += m.range.signal->gap_db();
    }
    EXPECT_LE((pa - pb).norm(), sim.scenario().uwb.info.max_range);
  });
  if (counts.nlos > 0 && counts.los > 0) {
    // NLOS ranges read long (mean excess 1.15 m), and their radio reports a weaker first path.
    EXPECT_GT(nlos_error / counts.nlos, los_error / counts.los + 0.7);
    EXPECT_GT(nlos_gap / counts.nlos, los_gap / counts.los + 8.0);
    EXPECT_LT(los_gap / counts.los, io::kLikelyNlosRssiGapDb);
    EXPECT_GT(nlos_gap / counts.nlos, io::kLikelyNlosRssiGapDb);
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

namespace {

TerrainSpec open_ground() {
  TerrainSpec t;
  t.min = {-50, -50};
  t.max = {50, 50};
  return t;
}

TrajectorySpec resting_at(double x) {
  TrajectorySpec spec;
  spec.waypoints = {{x, 0, 0}, {x + 0.5, 0, 0}};
  spec.rest_before = 1000;
  return spec;
}

/// Two radios in open space, 10 m apart, antennas 1 m up, at rest.
struct TwoRadiosInTheOpen {
  const World world{Terrain(open_ground()), {}};
  const Trajectory a{resting_at(0.0), &world.terrain()}, b{resting_at(10.0), &world.terrain()};
  std::vector<UwbRadio> radios() const { return {{0, &a, Eigen::Vector3d(0, 0, 1)}, {1, &b, Eigen::Vector3d(0, 0, 1)}}; }
};

}  // namespace

TEST(Uwb, RatePerPairAndDropouts) {
  // 20 Hz per pair, about 3% lost, noise sigma 0.10 m.
  const TwoRadiosInTheOpen two;
  UwbConfig config;
  const UwbSimulator uwb(config, two.world, two.radios(), 9);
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

TEST(Uwb, TheRadioReportsItsSignalOrNothingAndTheRangesStayTheSame) {
  // Received power 20 dB under its 1 m value at 10 m, the first path a few dB under that; a radio
  // that reports nothing measures the very same ranges.
  const TwoRadiosInTheOpen two;
  UwbConfig config;
  std::vector<io::UwbRange> reported, silent;
  const auto run = [&](std::vector<io::UwbRange>& out) {
    UwbSimulator(config, two.world, two.radios(), 9).run(0.0, 20.0, [&](const UwbMeasurement& m) { out.push_back(m.range); });
  };
  run(reported);
  config.signal_reported = false;
  run(silent);
  ASSERT_EQ(reported.size(), silent.size());
  ASSERT_GT(reported.size(), 300u);
  double gap_sum = 0.0, gap_sum2 = 0.0;
  for (std::size_t i = 0; i < reported.size(); ++i) {
    EXPECT_EQ(reported[i].range, silent[i].range);
    EXPECT_FALSE(silent[i].signal);
    ASSERT_TRUE(reported[i].signal);
    EXPECT_NEAR(reported[i].signal->rx_rssi_db, config.rssi_at_1m_dbm - 20.0, 1e-4);
    const double gap = reported[i].signal->gap_db();
    EXPECT_GE(gap, 0.0);
    gap_sum += gap;
    gap_sum2 += gap * gap;
  }
  const double n = static_cast<double>(reported.size());
  const double mean = gap_sum / n, sigma = std::sqrt(gap_sum2 / n - mean * mean);
  EXPECT_NEAR(mean, config.los_rssi_gap_db, 0.3);
  EXPECT_NEAR(sigma, config.rssi_gap_noise_db, 0.3);
}

namespace {
/// The two radios with a wall between them: every range is blocked.
struct TwoRadiosBehindAWall {
  const World world{Terrain(open_ground()), {[] {
                      Primitive wall;
                      wall.pose.translation() = Eigen::Vector3d(5, 0, 0);
                      wall.size = Eigen::Vector3d(0.2, 20, 5);
                      wall.name = "wall";
                      return wall;
                    }()}};
  const Trajectory a{resting_at(0.0), &world.terrain()}, b{resting_at(10.0), &world.terrain()};
  std::vector<UwbRadio> radios() const { return {{0, &a, Eigen::Vector3d(0, 0, 1)}, {1, &b, Eigen::Vector3d(0, 0, 1)}}; }
};
}  // namespace

// A held detour (UwbConfig::nlos_hold_s) keeps one excess over the blocked stretch, and a hidden
// fraction of the stretches (nlos_hidden_fraction) reports a line-of-sight signal gap.
TEST(Uwb, ABlockedStretchHoldsItsExcessAndSomeLookLikeLineOfSight) {
  const TwoRadiosBehindAWall two;
  UwbConfig config;
  config.info.noise = config.nlos_noise = 0.0;  // the excess alone, plus the pair's bias
  config.dropout = 0.0;
  config.rssi_gap_noise_db = 0.0;  // each gap at its mean: line of sight or not, without overlap
  auto excesses = [&](std::vector<io::UwbRange>& out) {
    out.clear();
    UwbSimulator(config, two.world, two.radios(), 9).run(0.0, 200.0, [&](const UwbMeasurement& m) {
      EXPECT_FALSE(m.range.true_los);
      out.push_back(m.range);
    });
  };
  std::vector<io::UwbRange> fresh, held;
  excesses(fresh);
  config.nlos_hold_s = 2.0;
  config.nlos_hidden_fraction = 0.5;
  excesses(held);
  ASSERT_EQ(fresh.size(), 4000u);
  ASSERT_EQ(held.size(), fresh.size());
  int fresh_changes = 0, held_changes = 0, hidden = 0, stretches = 0;
  for (std::size_t i = 1; i < fresh.size(); ++i) {
    fresh_changes += fresh[i].range != fresh[i - 1].range;
    const bool change = held[i].range != held[i - 1].range;
    held_changes += change;
    // Within a stretch the excess and whether it looks like line of sight stay as they were.
    if (!change) {
      EXPECT_EQ(held[i].signal->gap_db() < 10.0, held[i - 1].signal->gap_db() < 10.0) << i;
    }
  }
  for (std::size_t i = 0; i < held.size(); i += 41) {  // one range per stretch
    ++stretches;
    hidden += held[i].signal->gap_db() < 10.0;
  }
  EXPECT_GT(fresh_changes, 3900);               // a new excess every range
  EXPECT_GE(held_changes, 90);                  // one per 2 s (or a slot later: 2.05 s)
  EXPECT_LE(held_changes, 100);
  EXPECT_NEAR(hidden, stretches / 2, stretches / 5);
}
