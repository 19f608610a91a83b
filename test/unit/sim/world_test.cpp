// World ray casting: the column grid finds the same nearest hit as testing every primitive, and
// the hint (what the previous ray hit) changes nothing but the cost.
#include <gtest/gtest.h>

#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "colrio/sim/random.hpp"
#include "colrio/sim/scenario.hpp"
#include "colrio/sim/world.hpp"

using namespace colrio::sim;

namespace {

// Ground far away from the primitives, so that rays meet primitives only.
Terrain far_ground() {
  TerrainSpec t;
  t.min = {5000, 5000};
  t.max = {5001, 5001};
  return Terrain(t);
}

void expect_grid_matches_brute_force(const std::string& scenario_file, std::uint64_t seed) {
  const Scenario scenario = load_scenario(std::string(COLRIO_SOURCE_DIR) + "/deploy/scenarios/" + scenario_file);
  const World world(far_ground(), scenario.primitives);
  std::vector<World> singles;  // one world per primitive: the brute-force reference
  for (const auto& p : scenario.primitives) singles.emplace_back(far_ground(), std::vector<Primitive>{p});

  Eigen::AlignedBox3d box;
  for (const auto& p : scenario.primitives) box.extend(World::bounds(p));
  Rng rng(seed);
  int hits = 0;
  for (int k = 0; k < 3000; ++k) {
    // Origins over the primitives' footprint, below their tops; directions mostly near level.
    const Eigen::Vector3d o(rng.uniform(box.min().x(), box.max().x()), rng.uniform(box.min().y(), box.max().y()),
                            rng.uniform(0.3, 0.6 * box.max().z()));
    const double azimuth = rng.uniform(0, 2 * M_PI), elevation = rng.uniform(-0.3, 0.6);
    const Eigen::Vector3d d(std::cos(elevation) * std::cos(azimuth), std::cos(elevation) * std::sin(azimuth),
                            std::sin(elevation));
    std::optional<Hit> nearest;
    for (const auto& single : singles) {
      const auto h = single.cast(o, d, 100.0);
      if (h && (!nearest || h->t < nearest->t)) nearest = h;
    }
    const auto hit = world.cast(o, d, 100.0);
    ASSERT_EQ(hit.has_value(), nearest.has_value()) << scenario_file << " ray " << k;
    if (!hit) continue;
    ++hits;
    EXPECT_EQ(hit->t, nearest->t) << scenario_file << " ray " << k;
    // Any hint: a primitive hit or not, the ground, nothing.
    for (int hint : {Hit::kNothing, Hit::kGround, 0, static_cast<int>(rng.uniform() * scenario.primitives.size())}) {
      const auto hinted = world.cast(o, d, 100.0, hint);
      ASSERT_TRUE(hinted.has_value());
      EXPECT_EQ(hinted->t, hit->t) << scenario_file << " ray " << k << " hint " << hint;
    }
  }
  EXPECT_GT(hits, 150) << scenario_file;  // enough hits for the comparison to mean something
}

}  // namespace

TEST(World, ColumnGridFindsTheNearestPrimitive) {
  expect_grid_matches_brute_force("ugv3_campus.yaml", 1);
  expect_grid_matches_brute_force("tunnel3.yaml", 2);
  expect_grid_matches_brute_force("uav10_rings.yaml", 3);  // tori and tall poles over a wide area
}

TEST(World, GroundHintFindsAPrimitiveInFront) {
  // The previous ray hit the ground; this one meets a wall before the ground.
  TerrainSpec t;
  t.min = {-50, -50};
  t.max = {50, 50};
  Primitive wall;
  wall.pose.translation() = Eigen::Vector3d(5, 0, 1);
  wall.size = Eigen::Vector3d(0.5, 5, 1);
  const World world{Terrain(t), {wall}};
  const Eigen::Vector3d o(0, 0, 1), d = Eigen::Vector3d(1, 0, -0.1).normalized();
  const auto hit = world.cast(o, d, 100.0, Hit::kGround);
  ASSERT_TRUE(hit.has_value());
  EXPECT_EQ(hit->primitive, 0);
  EXPECT_NEAR(hit->t, 4.5 / d.x(), 1e-9);
  // And the ground behind it when the wall is not in the way.
  const auto ground = world.cast(o, Eigen::Vector3d(-1, 0, -0.1).normalized(), 100.0, 0);
  ASSERT_TRUE(ground.has_value());
  EXPECT_EQ(ground->primitive, Hit::kGround);
  EXPECT_NEAR(ground->t, std::hypot(10.0, 1.0), 1e-9);
}
