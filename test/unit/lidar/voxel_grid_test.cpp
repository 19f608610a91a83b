// Voxel-grid downsampling and range crop.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <stdexcept>
#include <tuple>

#include "colrio/io/pcd.hpp"
#include "colrio/lidar/range_filter.hpp"
#include "colrio/lidar/voxel_grid.hpp"

using colrio::geometry::PointCloud;
using colrio::lidar::crop_range;
using colrio::lidar::voxel_downsample;
using colrio::lidar::VoxelGrid;

namespace {

std::tuple<long, long, long> voxel_of(const Eigen::Vector3f& p, double leaf) {
  return {static_cast<long>(std::floor(p.x() / leaf)), static_cast<long>(std::floor(p.y() / leaf)),
          static_cast<long>(std::floor(p.z() / leaf))};
}

}  // namespace

TEST(VoxelGrid, CentroidAndAverageIntensityPerVoxel) {
  PointCloud in;
  // Two points in voxel (0,0,0), one in (1,0,0), one in (-1,-1,-1) for leaf 1.
  in.xyz = {{0.2f, 0.2f, 0.2f}, {0.6f, 0.4f, 0.8f}, {1.5f, 0.5f, 0.5f}, {-0.5f, -0.5f, -0.5f}};
  in.intensity = {10.f, 30.f, 5.f, 7.f};
  in.time = {0.f, 0.1f, 0.2f, 0.3f};
  const PointCloud out = voxel_downsample(in, 1.0);
  ASSERT_EQ(out.size(), 3u);
  EXPECT_TRUE(out.xyz[0].isApprox(Eigen::Vector3f(0.4f, 0.3f, 0.5f)));
  EXPECT_FLOAT_EQ(out.intensity[0], 20.f);
  EXPECT_EQ(out.xyz[1], in.xyz[2]);  // first-seen order
  EXPECT_EQ(out.xyz[2], in.xyz[3]);  // negative coordinates floor, not truncate
  EXPECT_FALSE(out.has_time());
  EXPECT_TRUE(out.consistent());
}

TEST(VoxelGrid, OnePointPerVoxelInsideItsVoxelOnRealScan) {
  const PointCloud scan = colrio::io::read_pcd(std::string(COLRIO_SHARED_DATA) + "/scans/251370668.pcd");
  const double leaf = 0.2;
  VoxelGrid grid(leaf);
  PointCloud out, again;
  grid.filter(scan, out);
  grid.filter(scan, again);  // buffers reused, same answer
  EXPECT_EQ(out.xyz, again.xyz);
  EXPECT_EQ(out.intensity, again.intensity);

  std::set<std::tuple<long, long, long>> occupied, produced;
  for (const auto& p : scan.xyz) occupied.insert(voxel_of(p, leaf));
  for (const auto& p : out.xyz) produced.insert(voxel_of(p, leaf));
  // The centroid of a voxel's points lies in the voxel (up to float rounding at its faces).
  EXPECT_EQ(out.size(), occupied.size());
  EXPECT_GE(produced.size(), out.size() * 999 / 1000);
  EXPECT_LT(out.size(), scan.size() / 3);
}

// A cloud given in parts (a map, one keyframe at a time) gives what filter gives on it whole, the
// grid's table growing as the voxels come; a part without intensity drops the channel.
TEST(VoxelGrid, PartsAddedOneByOneGiveTheWholeCloudsFilter) {
  const PointCloud scan = colrio::io::read_pcd(std::string(COLRIO_SHARED_DATA) + "/scans/251370668.pcd");
  const double leaf = 0.3;
  PointCloud whole;
  VoxelGrid(leaf).filter(scan, whole);
  VoxelGrid grid(leaf);
  grid.add(scan);  // a first use, then cleared: nothing of it stays
  grid.clear();
  const std::size_t parts = 7;
  for (std::size_t k = 0; k < parts; ++k) {
    PointCloud part;
    for (std::size_t i = k * scan.size() / parts; i < (k + 1) * scan.size() / parts; ++i) {
      part.xyz.push_back(scan.xyz[i]);
      part.intensity.push_back(scan.intensity[i]);
    }
    grid.add(part);
  }
  PointCloud merged;
  grid.result(merged);
  ASSERT_EQ(merged.size(), whole.size());
  EXPECT_EQ(merged.xyz, whole.xyz);
  EXPECT_EQ(merged.intensity, whole.intensity);

  PointCloud bare;
  bare.xyz = {{100.f, 100.f, 100.f}};
  grid.add(bare);
  grid.result(merged);
  EXPECT_EQ(merged.size(), whole.size() + 1);
  EXPECT_FALSE(merged.has_intensity());
}

TEST(VoxelGrid, SkipsNonFiniteAndFarPoints) {
  PointCloud in;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  in.xyz = {{nan, 0.f, 0.f}, {1e9f, 0.f, 0.f}, {1.f, 1.f, 1.f}};
  const PointCloud out = voxel_downsample(in, 0.1);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out.xyz[0], Eigen::Vector3f(1.f, 1.f, 1.f));
  EXPECT_TRUE(voxel_downsample(PointCloud{}, 0.1).empty());
}

TEST(VoxelGrid, RejectsBadInput) {
  EXPECT_THROW(VoxelGrid(0.0), std::invalid_argument);
  EXPECT_THROW(VoxelGrid(-1.0), std::invalid_argument);
  EXPECT_THROW(VoxelGrid(std::numeric_limits<double>::quiet_NaN()), std::invalid_argument);
  PointCloud bad;
  bad.xyz = {{0.f, 0.f, 0.f}};
  bad.intensity = {1.f, 2.f};
  EXPECT_THROW(voxel_downsample(bad, 0.1), std::invalid_argument);
}

TEST(RangeFilter, KeepsPointsInRangeWithAllChannels) {
  PointCloud in;
  in.xyz = {{0.5f, 0.f, 0.f}, {0.f, 3.f, 4.f}, {100.f, 0.f, 0.f},
            {std::numeric_limits<float>::infinity(), 0.f, 0.f}};
  in.intensity = {1.f, 2.f, 3.f, 4.f};
  in.ring = {0, 1, 2, 3};
  const PointCloud out = crop_range(in, 1.0, 50.0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out.xyz[0], Eigen::Vector3f(0.f, 3.f, 4.f));
  EXPECT_EQ(out.intensity[0], 2.f);
  EXPECT_EQ(out.ring[0], 1);
  EXPECT_THROW(crop_range(in, 2.0, 1.0), std::invalid_argument);
  EXPECT_THROW(crop_range(in, -1.0, 1.0), std::invalid_argument);
}
