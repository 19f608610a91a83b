// Scan Context++ polar context: element order, keys, rotation -> column shift, lateral
// augmentation, bad input.
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "colrio/io/pcd.hpp"
#include "colrio/place/alignment.hpp"
#include "colrio/place/scan_context.hpp"

namespace colrio::place {
namespace {

constexpr double kPi = 3.14159265358979323846;

geometry::PointCloud cloud_of(std::initializer_list<Eigen::Vector3f> points) {
  geometry::PointCloud c;
  for (const auto& p : points) c.xyz.push_back(p);
  return c;
}

geometry::PointCloud rotated(const geometry::PointCloud& cloud, double yaw) {
  // Built by hand so that z passes through exactly (AngleAxis gives R(2,2) = 1 - 1 ulp).
  Eigen::Matrix3f R = Eigen::Matrix3f::Identity();
  R(0, 0) = R(1, 1) = static_cast<float>(std::cos(yaw));
  R(1, 0) = static_cast<float>(std::sin(yaw));
  R(0, 1) = -R(1, 0);
  geometry::PointCloud out;
  for (const auto& p : cloud.xyz) out.xyz.push_back(R * p);
  return out;
}

geometry::PointCloud translated(const geometry::PointCloud& cloud, const Eigen::Vector3f& t) {
  geometry::PointCloud out;
  for (const auto& p : cloud.xyz) out.xyz.push_back(p + t);
  return out;
}

// A street-like scene around the sensor: ground, building walls of random heights and poles,
// sampled densely and irregularly so that no structure is aligned with the sector grid.
geometry::PointCloud synthetic_scene(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  geometry::PointCloud c;
  for (int i = 0; i < 20000; ++i) {  // ground at -1.5 m
    const float r = 2.0f + 60.0f * u(rng), a = 2.0f * static_cast<float>(kPi) * u(rng);
    c.xyz.emplace_back(r * std::cos(a), r * std::sin(a), -1.5f + 0.05f * u(rng));
  }
  for (int w = 0; w < 25; ++w) {  // walls: a segment of random length, direction and height
    const float cx = -60.0f + 120.0f * u(rng), cy = -60.0f + 120.0f * u(rng);
    const float dir = 2.0f * static_cast<float>(kPi) * u(rng), length = 5.0f + 20.0f * u(rng);
    const float height = 2.0f + 15.0f * u(rng);
    for (int i = 0; i < 600; ++i) {
      const float s = length * (u(rng) - 0.5f);
      c.xyz.emplace_back(cx + s * std::cos(dir), cy + s * std::sin(dir), -1.5f + height * u(rng));
    }
  }
  for (int p = 0; p < 40; ++p) {  // poles
    const float px = -50.0f + 100.0f * u(rng), py = -50.0f + 100.0f * u(rng), height = 3.0f + 5.0f * u(rng);
    for (int i = 0; i < 40; ++i) c.xyz.emplace_back(px, py, -1.5f + height * u(rng));
  }
  return c;
}

TEST(ScanContext, ElementOrderIsRowMajorRingBySectorCounterClockwiseFromX) {
  ScanContextParams params;  // 20 x 60 over 80 m: rings of 4 m, sectors of 6 degrees
  // Ring 2 (8..12 m), sector 0 (just counter-clockwise of +x), height 1 m above the sensor.
  // Ring 0, sector 15 (90..96 degrees, towards +y). Ring 19, sector 45 (-90 degrees = 270).
  const auto c = cloud_of({{10.0f, 0.1f, 1.0f},
                           {0.1f * std::cos(1.6f), 3.0f * std::sin(1.6f), -0.5f},
                           {0.5f, -78.0f, 4.0f}});
  const ScanContext sc = ScanContext::from_cloud(c, params);
  ASSERT_EQ(sc.rings(), 20);
  ASSERT_EQ(sc.sectors(), 60);
  EXPECT_FLOAT_EQ(sc.values()[2 * 60 + 0], 1.0f + params.height_offset);
  EXPECT_FLOAT_EQ(sc.at(2, 0), 1.0f + params.height_offset);
  EXPECT_FLOAT_EQ(sc.at(0, 15), -0.5f + params.height_offset);
  EXPECT_FLOAT_EQ(sc.at(19, 45), 4.0f + params.height_offset);
  int occupied = 0;
  for (float v : sc.values()) occupied += v > 0.0f;
  EXPECT_EQ(occupied, 3);
}

TEST(ScanContext, BinKeepsTheHighestPointAndClampsBelowTheOffset) {
  ScanContextParams params;
  params.height_offset = 1.0f;
  const auto c = cloud_of({{5.0f, 0.2f, 0.5f}, {5.1f, 0.2f, 2.5f}, {5.2f, 0.2f, -0.3f},  // one bin
                           {20.0f, 0.2f, -3.0f},                                        // below -offset
                           {85.0f, 0.0f, 1.0f}});                                       // beyond max_radius
  const ScanContext sc = ScanContext::from_cloud(c, params);
  EXPECT_FLOAT_EQ(sc.at(1, 0), 3.5f);
  EXPECT_FLOAT_EQ(sc.at(5, 0), 0.0f);
  float total = 0.0f;
  for (float v : sc.values()) total += v;
  EXPECT_FLOAT_EQ(total, 3.5f);
}

TEST(ScanContext, KeysAreRowAndColumnMeans) {
  std::vector<float> v(3 * 4);
  for (std::size_t k = 0; k < v.size(); ++k) v[k] = static_cast<float>(k);  // row r = 4r .. 4r+3
  const ScanContext sc = ScanContext::from_row_major(3, 4, v);
  ASSERT_EQ(sc.ring_key().size(), 3u);
  ASSERT_EQ(sc.sector_key().size(), 4u);
  EXPECT_FLOAT_EQ(sc.ring_key()[0], 1.5f);
  EXPECT_FLOAT_EQ(sc.ring_key()[2], 9.5f);
  EXPECT_FLOAT_EQ(sc.sector_key()[0], 4.0f);
  EXPECT_FLOAT_EQ(sc.sector_key()[3], 7.0f);
  EXPECT_FLOAT_EQ(sc.column_norms()[1], std::sqrt(1.0f + 25.0f + 81.0f));
}

geometry::PointCloud real_scan(const char* name) {
  return io::read_pcd(std::string(COLRIO_SHARED_DATA) + "/scans/" + name);
}

// The test, on a real street scan (69k points): rotated about the vertical axis it gives
// the same ring key and a column shift equal to the rotation (within one sector), for rotations
// in both directions and across the wrap, with the default coarse-to-fine search and the
// exhaustive one. The ring key is exactly the same for whole-sector rotations (next test); in
// between, points near sector edges change bins, which moves the sparse outer rings by about 10%.
TEST(ScanContext, RotationKeepsRingKeyAndShiftsColumns) {
  const ScanContextParams params;
  const geometry::PointCloud scan = real_scan("251370668.pcd");
  const ScanContext reference = ScanContext::from_cloud(scan, params);
  const double sector = 2.0 * kPi / params.sectors;
  for (const double degrees : {0.0, 3.0, 37.0, 90.0, 133.3, 180.0, -25.0, -97.0, 271.0, 359.0}) {
    const double theta = degrees * kPi / 180.0;
    const ScanContext query = ScanContext::from_cloud(rotated(scan, theta), params);
    double ring_key_error = 0.0, ring_key_norm = 0.0;
    for (int r = 0; r < params.rings; ++r) {
      ring_key_error += std::pow(query.ring_key()[r] - reference.ring_key()[r], 2);
      ring_key_norm += std::pow(reference.ring_key()[r], 2);
    }
    EXPECT_LT(std::sqrt(ring_key_error / ring_key_norm), 0.15) << degrees;
    for (const float ratio : {0.1f, 0.5f}) {
      const Alignment a = align(query, reference, AlignmentOptions{ratio});
      double expected = std::fmod(theta / sector, params.sectors);
      if (expected < 0) expected += params.sectors;
      double off = std::abs(a.column_shift - expected);
      off = std::min(off, params.sectors - off);
      EXPECT_LE(off, 1.0) << degrees << " deg, search ratio " << ratio << ": shift " << a.column_shift;
      // yaw is candidate_T_query's rotation: -theta, wrapped.
      const double yaw_error = std::remainder(a.yaw + theta, 2.0 * kPi);
      EXPECT_LE(std::abs(yaw_error), sector + 1e-9) << degrees;
      EXPECT_LT(a.distance, 0.1f) << degrees;
    }
  }
}

TEST(ScanContext, RotationByWholeSectorsIsAnExactColumnShift) {
  ScanContextParams params;
  params.sectors = 8;  // 45 degree sectors; the scene is sampled away from the edges
  params.rings = 4;
  params.max_radius = 40.0f;
  geometry::PointCloud c;
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.05f, 0.95f);
  for (int i = 0; i < 400; ++i) {
    const float a = (static_cast<float>(i % 8) + u(rng)) * static_cast<float>(kPi) / 4.0f;
    const float r = 1.0f + 38.0f * u(rng);
    c.xyz.emplace_back(r * std::cos(a), r * std::sin(a), 5.0f * u(rng));
  }
  const ScanContext reference = ScanContext::from_cloud(c, params);
  for (int k = 0; k < 8; ++k) {
    const ScanContext query = ScanContext::from_cloud(rotated(c, k * kPi / 4.0), params);
    EXPECT_EQ(query.ring_key(), reference.ring_key());
    for (int r = 0; r < params.rings; ++r)
      for (int s = 0; s < params.sectors; ++s)
        EXPECT_FLOAT_EQ(query.at(r, (s + k) % params.sectors), reference.at(r, s)) << k;
    const Alignment a = align(query, reference);
    EXPECT_EQ(a.column_shift, k);
    EXPECT_NEAR(a.distance, 0.0f, 1e-6f);
  }
}

TEST(ScanContext, RealStreetScanRotatedAndRevisited) {
  const geometry::PointCloud target = real_scan("251370668.pcd");
  const geometry::PointCloud source = real_scan("251371071.pcd");
  const ScanContextParams params;
  const ScanContext t = ScanContext::from_cloud(target, params);
  // The two real scans are 0.5 m and 0.6 degrees apart: a revisit with no rotation.
  const Alignment revisit = align(ScanContext::from_cloud(source, params), t);
  EXPECT_LT(revisit.distance, 0.15f);
  EXPECT_TRUE(revisit.column_shift == 0 || revisit.column_shift == 1 || revisit.column_shift == params.sectors - 1);
  const double theta = 100.0 * kPi / 180.0;
  const Alignment turned = align(ScanContext::from_cloud(rotated(source, theta), params), t);
  EXPECT_LT(turned.distance, 0.15f);
  EXPECT_LE(std::abs(std::remainder(turned.yaw + theta, 2.0 * kPi)), 2.0 * kPi / params.sectors);
}

TEST(ScanContext, DifferentPlacesAreFarApart) {
  const ScanContextParams params;
  const ScanContext a = ScanContext::from_cloud(synthetic_scene(1), params);
  const ScanContext b = ScanContext::from_cloud(synthetic_scene(2), params);
  EXPECT_GT(align(a, b).distance, 0.2f);
  EXPECT_NEAR(align(a, a).distance, 0.0f, 1e-6f);
}

// A query taken d metres to the left of the keyframe matches the keyframe's root-shifted copy for
// +d better than the keyframe's own descriptor: the reason for the lateral augmentation.
TEST(ScanContext, LateralAugmentationMatchesAShiftedVisit) {
  const ScanContextParams params;
  const geometry::PointCloud scene = synthetic_scene(11);
  const float d = 2.0f;
  const auto augmented = augment_laterally(scene, params, {-d, 0.0f, d});
  ASSERT_EQ(augmented.size(), 2u);  // the zero offset is the keyframe's own descriptor
  EXPECT_FLOAT_EQ(augmented[1].lateral_offset, d);
  // The same scene seen from (0, d): every point's coordinates are d less in y. Turned around too.
  const geometry::PointCloud seen_from_left = rotated(translated(scene, {0.0f, -d, 0.0f}), kPi);
  const ScanContext query = ScanContext::from_cloud(seen_from_left, params);
  const Alignment own = align(query, ScanContext::from_cloud(scene, params));
  const Alignment shifted = align(query, augmented[1].descriptor);
  EXPECT_LT(shifted.distance, 0.05f);
  EXPECT_LT(shifted.distance, own.distance * 0.5f);
  EXPECT_LE(std::abs(std::remainder(shifted.yaw + kPi, 2.0 * kPi)), 2.0 * kPi / params.sectors);
  // Same result as describing the cloud around the shifted origin directly.
  const ScanContext direct = ScanContext::from_cloud(scene, params, Eigen::Vector2f(0.0f, d));
  EXPECT_EQ(direct.values(), augmented[1].descriptor.values());
}

TEST(ScanContext, EmptyCloudGivesAnAllZeroDescriptorThatMatchesNothing) {
  const ScanContextParams params;
  const ScanContext empty = ScanContext::from_cloud(geometry::PointCloud{}, params);
  EXPECT_FALSE(empty.empty());
  for (float v : empty.values()) EXPECT_EQ(v, 0.0f);
  EXPECT_FLOAT_EQ(align(empty, ScanContext::from_cloud(synthetic_scene(1), params)).distance, 1.0f);
}

TEST(ScanContext, NonFinitePointIsAnErrorNamingThePoint) {
  auto c = cloud_of({{1.0f, 2.0f, 0.0f}, {std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f}});
  try {
    ScanContext::from_cloud(c, ScanContextParams{});
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("point 1 of 2"), std::string::npos) << e.what();
  }
  c.xyz[1] = {0.0f, std::numeric_limits<float>::infinity(), 0.0f};
  EXPECT_THROW(ScanContext::from_cloud(c, ScanContextParams{}), std::invalid_argument);
}

TEST(ScanContext, BadParamsAndMatricesAreErrors) {
  ScanContextParams p;
  p.rings = 0;
  EXPECT_THROW(ScanContext::from_cloud({}, p), std::invalid_argument);
  p = {};
  p.sectors = 70000;
  EXPECT_THROW(p.validate(), std::invalid_argument);
  p = {};
  p.max_radius = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(p.validate(), std::invalid_argument);
  p = {};
  p.height_offset = std::numeric_limits<float>::infinity();
  EXPECT_THROW(p.validate(), std::invalid_argument);
  EXPECT_THROW(augment_laterally({}, ScanContextParams{}, {std::numeric_limits<float>::quiet_NaN()}),
               std::invalid_argument);

  EXPECT_THROW(ScanContext::from_row_major(2, 3, std::vector<float>(5)), std::invalid_argument);
  EXPECT_THROW(ScanContext::from_row_major(0, 3, {}), std::invalid_argument);
  std::vector<float> v(6, 1.0f);
  v[4] = std::numeric_limits<float>::quiet_NaN();
  try {
    ScanContext::from_row_major(2, 3, v);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("ring 1, sector 1"), std::string::npos) << e.what();
  }
  v[4] = -1.0f;
  EXPECT_THROW(ScanContext::from_row_major(2, 3, v), std::invalid_argument);
}

TEST(ScanContext, AlignRejectsShapeMismatchAndEmpty) {
  const ScanContext a = ScanContext::from_row_major(2, 3, std::vector<float>(6, 1.0f));
  const ScanContext b = ScanContext::from_row_major(3, 2, std::vector<float>(6, 1.0f));
  EXPECT_THROW(align(a, b), std::invalid_argument);
  EXPECT_THROW(align(a, ScanContext{}), std::invalid_argument);
  EXPECT_THROW(align(a, a, AlignmentOptions{-1.0f}), std::invalid_argument);
}

}  // namespace
}  // namespace colrio::place
