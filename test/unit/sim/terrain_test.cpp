// Terrain ray casting: hits lie exactly on the bilinear ray-casting surface, with no earlier
// crossing, and their normals are the surface's.
#include <gtest/gtest.h>

#include <cmath>

#include "colrio/sim/random.hpp"
#include "colrio/sim/terrain.hpp"
#include "test_paths.hpp"

using namespace colrio::sim;

namespace {

// Height of the ray above the ray-casting surface at t.
double clearance(const Terrain& terrain, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t) {
  const Eigen::Vector3d p = o + t * d;
  return p.z() - terrain.grid_height(p.x(), p.y());
}

}  // namespace

TEST(Terrain, HitsLieOnTheSurfaceWithNoEarlierCrossing) {
  TerrainSpec spec = colrio::test::hilly_terrain();
  spec.bumps.push_back({{-20, -20}, 3.0, 2.0});  // steep: several cells rise above grazing rays
  const Terrain terrain(spec);
  Rng rng(7);
  int hits = 0, grazing = 0;
  for (int k = 0; k < 2000; ++k) {
    const Eigen::Vector2d xy(rng.uniform(-40, 40), rng.uniform(-40, 40));
    const Eigen::Vector3d o(xy.x(), xy.y(), terrain.grid_height(xy.x(), xy.y()) + rng.uniform(0.2, 3.0));
    const double azimuth = rng.uniform(0, 2 * M_PI), elevation = rng.uniform(-0.5, 0.1);
    const Eigen::Vector3d d(std::cos(elevation) * std::cos(azimuth), std::cos(elevation) * std::sin(azimuth),
                            std::sin(elevation));
    double t;
    Eigen::Vector3d n;
    if (!terrain.intersect(o, d, 100.0, t, n)) {
      // A miss: the ray stays above the surface all along (checked every centimetre).
      for (double s = 0.0; s <= 100.0; s += 0.01) {
        const Eigen::Vector3d p = o + s * d;
        if (terrain.contains(p.x(), p.y())) {
          ASSERT_GT(clearance(terrain, o, d, s), 0.0) << k << " at " << s;
        }
      }
      continue;
    }
    ++hits;
    if (elevation > -0.05) ++grazing;
    EXPECT_NEAR(clearance(terrain, o, d, t), 0.0, 1e-9) << k;
    for (double s = 0.0; s < t - 1e-6; s += 0.01) ASSERT_GT(clearance(terrain, o, d, s), 0.0) << k << " at " << s;
    // The normal is the surface's: perpendicular to its slope along x and y (finite differences).
    const Eigen::Vector3d p = o + t * d;
    const double h = 1e-4, z = terrain.grid_height(p.x(), p.y());
    const Eigen::Vector3d along_x(h, 0.0, terrain.grid_height(p.x() + h, p.y()) - z);
    const Eigen::Vector3d along_y(0.0, h, terrain.grid_height(p.x(), p.y() + h) - z);
    EXPECT_NEAR(n.norm(), 1.0, 1e-12);
    EXPECT_GT(n.z(), 0.0);
    EXPECT_NEAR(n.dot(along_x.normalized()), 0.0, 1e-3) << k;
    EXPECT_NEAR(n.dot(along_y.normalized()), 0.0, 1e-3) << k;
  }
  EXPECT_GT(hits, 1500);
  EXPECT_GT(grazing, 50);
}

TEST(Terrain, RayFromUnderTheSurfaceStopsAtOnce) {
  const Terrain terrain(colrio::test::hilly_terrain());
  const Eigen::Vector3d o(3.0, 4.0, terrain.grid_height(3.0, 4.0) - 0.5);
  double t = -1.0;
  Eigen::Vector3d n;
  ASSERT_TRUE(terrain.intersect(o, Eigen::Vector3d(0.6, 0.0, 0.8), 50.0, t, n));
  EXPECT_EQ(t, 0.0);
  // Entering the ground's rectangle from the side below the surface: the hit is on its edge.
  const Eigen::Vector3d outside(-120.0, 0.0, terrain.grid_height(-100.0, 0.0) - 1.0);
  ASSERT_TRUE(terrain.intersect(outside, Eigen::Vector3d::UnitX(), 50.0, t, n));
  EXPECT_NEAR(t, 20.0, 1e-9);
}
