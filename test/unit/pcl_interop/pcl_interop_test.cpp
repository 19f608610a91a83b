// colrio_pcl_interop: conversions to and from pcl::PointCloud<PointXYZI>, and maps written through
// pcl::io that PCL's own readers (as pcl_viewer uses them) and our reader open with the same points.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include "colrio/io/pcd.hpp"
#include "colrio/pcl_interop/pcl_cloud.hpp"

namespace {

namespace fs = std::filesystem;
using colrio::geometry::PointCloud;
using colrio::pcl_interop::from_pcl;
using colrio::pcl_interop::MapFormat;
using colrio::pcl_interop::to_pcl;
using colrio::pcl_interop::write_pcl_map;

std::uint32_t bits(float f) {
  std::uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  return u;
}

// xyz and intensity equal bit for bit (so -0 differs from +0 and NaN payloads would count).
void expect_same_points(const PointCloud& expected, const PointCloud& actual) {
  ASSERT_EQ(expected.size(), actual.size());
  ASSERT_EQ(expected.size(), expected.intensity.size());
  ASSERT_EQ(actual.size(), actual.intensity.size());
  std::size_t differing = 0;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    bool same = bits(expected.intensity[i]) == bits(actual.intensity[i]);
    for (int a = 0; a < 3; ++a) same = same && bits(expected.xyz[i][a]) == bits(actual.xyz[i][a]);
    if (!same && differing++ < 3)
      ADD_FAILURE() << "point " << i << ": expected " << expected.xyz[i].transpose() << " i "
                    << expected.intensity[i] << ", got " << actual.xyz[i].transpose() << " i " << actual.intensity[i];
  }
  EXPECT_EQ(differing, 0u);
}

PointCloud random_cloud(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> coord(-80.f, 80.f), value(0.f, 255.f);
  PointCloud c;
  for (std::size_t i = 0; i < n; ++i) {
    c.xyz.emplace_back(coord(rng), coord(rng), coord(rng));
    c.intensity.push_back(value(rng));
  }
  // Values a lossy path would change: signed zero, a denormal, the extremes of float.
  c.xyz.emplace_back(-0.f, std::numeric_limits<float>::denorm_min(), std::numeric_limits<float>::max());
  c.intensity.push_back(std::numeric_limits<float>::lowest());
  return c;
}

PointCloud real_scan() {
  return colrio::io::read_pcd(std::string(COLRIO_SHARED_DATA) + "/scans/251370668.pcd");
}

// A fresh directory per test, removed afterwards.
class PclInteropFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::path(::testing::TempDir()) / (std::string("colrio_pcl_interop_") + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

TEST(PclInterop, ToPclAndBackReproducesTheCloudBitForBit) {
  const PointCloud cloud = random_cloud(5000, 7);
  const pcl::PointCloud<pcl::PointXYZI> p = to_pcl(cloud);
  EXPECT_EQ(p.size(), cloud.size());
  EXPECT_EQ(p.height, 1u);
  EXPECT_EQ(p.width, cloud.size());
  EXPECT_TRUE(p.is_dense);
  colrio::pcl_interop::FromPclInfo info;
  const PointCloud back = from_pcl(p, &info);
  EXPECT_EQ(info.points_in, cloud.size());
  EXPECT_EQ(info.dropped_non_finite, 0u);
  expect_same_points(cloud, back);
  EXPECT_FALSE(back.has_time());
  EXPECT_FALSE(back.has_ring());
}

TEST(PclInterop, ACloudWithoutIntensityGetsZeroIntensity) {
  PointCloud cloud = random_cloud(10, 1);
  cloud.intensity.clear();
  const pcl::PointCloud<pcl::PointXYZI> p = to_pcl(cloud);
  ASSERT_EQ(p.size(), cloud.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    EXPECT_EQ(p[i].intensity, 0.f);
    EXPECT_EQ(p[i].x, cloud.xyz[i].x());
  }
}

TEST(PclInterop, ToPclRejectsAnIntensityChannelOfTheWrongSize) {
  PointCloud cloud = random_cloud(10, 2);
  cloud.intensity.pop_back();
  EXPECT_THROW(to_pcl(cloud), std::invalid_argument);
}

TEST(PclInterop, FromPclDropsAndCountsNonFinitePoints) {
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  pcl::PointCloud<pcl::PointXYZI> organised(3, 2);  // width 3, height 2, as a sensor's missing returns
  const float coords[6][3] = {{1, 2, 3}, {nan, 0, 0}, {4, 5, 6}, {0, inf, 0}, {0, 0, -inf}, {7, 8, 9}};
  for (int i = 0; i < 6; ++i) {
    organised[i].x = coords[i][0];
    organised[i].y = coords[i][1];
    organised[i].z = coords[i][2];
    organised[i].intensity = static_cast<float>(10 * i);
  }
  organised.is_dense = false;
  colrio::pcl_interop::FromPclInfo info;
  const PointCloud c = from_pcl(organised, &info);
  EXPECT_EQ(info.points_in, 6u);
  EXPECT_EQ(info.dropped_non_finite, 3u);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c.xyz[0], Eigen::Vector3f(1, 2, 3));
  EXPECT_EQ(c.xyz[1], Eigen::Vector3f(4, 5, 6));
  EXPECT_EQ(c.xyz[2], Eigen::Vector3f(7, 8, 9));
  EXPECT_EQ(c.intensity, (std::vector<float>{0.f, 20.f, 50.f}));
}

// The same real scan through four paths: our writer / PCL's compressed writer, read by our reader /
// by pcl::io::loadPCDFile. All four give the scan's points exactly.
TEST_F(PclInteropFiles, PclCompressedPcdAndNativePcdOpenWithTheSamePointsInBothReaders) {
  PointCloud scan = real_scan();
  ASSERT_GT(scan.size(), 10000u);
  ASSERT_TRUE(scan.has_intensity());
  // time and ring as our writer stores them (float, uint16): PCL's reader must skip them.
  for (std::size_t i = 0; i < scan.size(); ++i) {
    scan.time.push_back(1e-6f * static_cast<float>(i));
    scan.ring.push_back(static_cast<std::uint16_t>(i % 16));
  }
  const std::string pcl_written = path("pcl.pcd"), native_written = path("native.pcd");
  write_pcl_map(pcl_written, scan);
  colrio::io::write_pcd(native_written, scan);

  colrio::io::PcdReadInfo info;
  const PointCloud ours_of_pcl = colrio::io::read_pcd(pcl_written, &info);
  EXPECT_EQ(info.data_format, "binary_compressed");
  const PointCloud ours_of_native = colrio::io::read_pcd(native_written);
  expect_same_points(ours_of_native, ours_of_pcl);
  PointCloud expected = scan;
  expected.time.clear();
  expected.ring.clear();
  expect_same_points(expected, PointCloud{ours_of_native.xyz, ours_of_native.intensity, {}, {}});

  for (const std::string& file : {pcl_written, native_written}) {
    SCOPED_TRACE(file);
    pcl::PointCloud<pcl::PointXYZI> loaded;
    ASSERT_EQ(pcl::io::loadPCDFile(file, loaded), 0);
    expect_same_points(expected, from_pcl(loaded));
  }
}

TEST_F(PclInteropFiles, PlyWrittenThroughPclReadsBackThroughPcl) {
  const PointCloud scan = real_scan();
  for (const char* name : {"map.ply", "MAP.PLY"}) {
    write_pcl_map(path(name), scan);
    pcl::PointCloud<pcl::PointXYZI> loaded;
    ASSERT_EQ(pcl::io::loadPLYFile(path(name), loaded), 0);
    expect_same_points(scan, from_pcl(loaded));
  }
}

TEST_F(PclInteropFiles, AnExplicitFormatOverridesTheExtension) {
  const PointCloud cloud = random_cloud(100, 3);
  write_pcl_map(path("map.bin"), cloud, MapFormat::kPcdBinaryCompressed);
  pcl::PointCloud<pcl::PointXYZI> loaded;
  ASSERT_EQ(pcl::io::loadPCDFile(path("map.bin"), loaded), 0);
  expect_same_points(cloud, from_pcl(loaded));
}

void expect_throw_naming(const std::string& path, const PointCloud& cloud, bool invalid_argument) {
  try {
    write_pcl_map(path, cloud);
    ADD_FAILURE() << path << ": no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_TRUE(invalid_argument) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  } catch (const std::runtime_error& e) {
    EXPECT_FALSE(invalid_argument) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST_F(PclInteropFiles, WritingIntoAMissingDirectoryThrowsNamingThePath) {
  const PointCloud cloud = random_cloud(100, 4);
  for (const char* name : {"missing/map.pcd", "missing/map.ply"}) {
    SCOPED_TRACE(name);
    expect_throw_naming(path(name), cloud, false);
    EXPECT_FALSE(fs::exists(path(name)));
  }
}

TEST_F(PclInteropFiles, AnUnknownExtensionThrowsNamingThePath) {
  const PointCloud cloud = random_cloud(100, 5);
  for (const char* name : {"map.xyz", "map", "maps.pcd/map"}) {
    SCOPED_TRACE(name);
    expect_throw_naming(path(name), cloud, true);
    EXPECT_FALSE(fs::exists(path(name)));
  }
}

}  // namespace
