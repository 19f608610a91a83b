// PCD reading and writing: the real scans, round trips in every data format, and damaged files.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>

#include "colrio/io/pcd.hpp"

namespace fs = std::filesystem;
using colrio::geometry::PointCloud;
using colrio::io::PcdReadInfo;
using colrio::io::read_pcd;
using colrio::io::write_pcd;

namespace {

const std::string kScans = std::string(COLRIO_SHARED_DATA) + "/scans/";

class PcdTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("colrio_pcd_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
            "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string file(const std::string& name) const { return (dir_ / name).string(); }
  void write_bytes(const std::string& path, const std::string& bytes) const {
    std::ofstream(path, std::ios::binary) << bytes;
  }
  static std::string read_bytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  }
  // Expects read_pcd to throw with a message naming the file and containing `what`.
  static void expect_error(const std::string& path, const std::string& what) {
    try {
      read_pcd(path);
      FAIL() << "no exception for " << path;
    } catch (const std::runtime_error& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(path), std::string::npos) << msg;
      EXPECT_NE(msg.find(what), std::string::npos) << msg;
    }
  }
  fs::path dir_;
};

PointCloud random_cloud(std::size_t n, bool with_channels) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-50.f, 50.f);
  PointCloud c;
  for (std::size_t i = 0; i < n; ++i) {
    c.xyz.emplace_back(u(rng), u(rng), u(rng));
    if (with_channels) {
      c.intensity.push_back(std::abs(u(rng)));
      c.time.push_back(static_cast<float>(i) * 1e-4f);
      c.ring.push_back(static_cast<std::uint16_t>(i % 16));
    }
  }
  return c;
}

}  // namespace

TEST_F(PcdTest, ReadsRealBinaryScans) {
  PcdReadInfo info;
  const PointCloud target = read_pcd(kScans + "251370668.pcd", &info);
  EXPECT_EQ(info.points_in_file, 69088u);
  EXPECT_EQ(info.data_format, "binary");
  EXPECT_EQ(target.size() + info.dropped_non_finite, 69088u);
  ASSERT_TRUE(target.has_intensity());
  EXPECT_TRUE(target.consistent());
  EXPECT_FALSE(target.has_time());
  double max_range = 0.0;
  for (const auto& p : target.xyz) {
    ASSERT_TRUE(p.allFinite());
    max_range = std::max(max_range, static_cast<double>(p.norm()));
  }
  EXPECT_GT(max_range, 10.0);   // an outdoor street scan
  EXPECT_LT(max_range, 500.0);  // and not garbage floats
  const PointCloud source = read_pcd(kScans + "251371071.pcd");
  EXPECT_GT(source.size(), 60000u);
}

TEST_F(PcdTest, ReadsUint8IntensityAndSkipsOtherFields) {
  // Nebula's VLP-16 reference: intensity is U 1, with more fields after it.
  const PointCloud c = read_pcd(std::string(COLRIO_SHARED_DATA) + "/rosbag2/vlp16_decoded_reference.pcd");
  EXPECT_EQ(c.size(), 14831u);
  ASSERT_TRUE(c.has_intensity());
  for (float i : c.intensity) ASSERT_TRUE(i >= 0.f && i <= 255.f && i == std::floor(i));
}

TEST_F(PcdTest, BinaryRoundTripKeepsAllChannels) {
  const PointCloud c = random_cloud(1000, true);
  write_pcd(file("rt.pcd"), c);
  const PointCloud r = read_pcd(file("rt.pcd"));
  ASSERT_EQ(r.size(), c.size());
  EXPECT_EQ(r.xyz, c.xyz);
  EXPECT_EQ(r.intensity, c.intensity);
  EXPECT_EQ(r.time, c.time);
  EXPECT_EQ(r.ring, c.ring);

  const PointCloud plain = random_cloud(10, false);
  write_pcd(file("plain.pcd"), plain);
  const PointCloud r2 = read_pcd(file("plain.pcd"));
  EXPECT_EQ(r2.xyz, plain.xyz);
  EXPECT_FALSE(r2.has_intensity());
}

TEST_F(PcdTest, EmptyCloudRoundTrips) {
  write_pcd(file("empty.pcd"), PointCloud{});
  EXPECT_TRUE(read_pcd(file("empty.pcd")).empty());
}

TEST_F(PcdTest, ReadsAsciiAndDropsNonFinitePoints) {
  write_bytes(file("a.pcd"),
              "# comment\nVERSION .7\nFIELDS x y z rgb intensity\nSIZE 4 4 4 4 4\nTYPE F F F F F\n"
              "COUNT 1 1 1 1 1\nWIDTH 2\nHEIGHT 2\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA ascii\n"
              "1 2 3 0 10\n"
              "nan nan nan 0 0\n"
              "\n"
              "4.5 -5 6e1 0 20\n"
              "7 inf 9 0 30\n");
  PcdReadInfo info;
  const PointCloud c = read_pcd(file("a.pcd"), &info);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(info.dropped_non_finite, 2u);
  EXPECT_EQ(c.xyz[1], Eigen::Vector3f(4.5f, -5.f, 60.f));
  EXPECT_EQ(c.intensity[1], 20.f);
}

TEST_F(PcdTest, ReadsBinaryCompressed) {
  // LZF literal runs (control byte = run length - 1, at most 32 bytes) are a valid LZF stream, so
  // a binary_compressed file can be built without a compressor. Layout: each field's block in turn.
  const PointCloud c = random_cloud(50, false);
  std::string plain;
  for (int axis = 0; axis < 3; ++axis)
    for (const auto& p : c.xyz) plain.append(reinterpret_cast<const char*>(&p[axis]), 4);
  std::string lzf;
  for (std::size_t i = 0; i < plain.size(); i += 32) {
    const std::size_t run = std::min<std::size_t>(32, plain.size() - i);
    lzf.push_back(static_cast<char>(run - 1));
    lzf.append(plain, i, run);
  }
  std::string bytes = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 50\n"
                      "HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 50\nDATA binary_compressed\n";
  const std::uint32_t sizes[2] = {static_cast<std::uint32_t>(lzf.size()),
                                  static_cast<std::uint32_t>(plain.size())};
  bytes.append(reinterpret_cast<const char*>(sizes), 8);
  write_bytes(file("c.pcd"), bytes + lzf);
  PcdReadInfo info;
  EXPECT_EQ(read_pcd(file("c.pcd"), &info).xyz, c.xyz);
  EXPECT_EQ(info.data_format, "binary_compressed");

  write_bytes(file("c_trunc.pcd"), bytes + lzf.substr(0, lzf.size() / 2));
  expect_error(file("c_trunc.pcd"), "truncated");
  std::string garbage = lzf;
  garbage[0] = static_cast<char>(0xE0);  // a back-reference before the start of the output
  write_bytes(file("c_bad.pcd"), bytes + garbage);
  expect_error(file("c_bad.pcd"), "corrupt");
}

TEST_F(PcdTest, ReadsBinaryCompressedBackReferences) {
  // Every point at (1.5, -2, 3): each 200-byte field block is one literal float and one
  // back-reference (distance 4, length 196 = 2 + 7 + 187) that copies overlapping output.
  const float values[3] = {1.5f, -2.f, 3.f};
  std::string lzf;
  for (float v : values) {
    lzf.push_back(3);
    lzf.append(reinterpret_cast<const char*>(&v), 4);
    lzf.push_back(static_cast<char>(0xE0));
    lzf.push_back(static_cast<char>(187));
    lzf.push_back(3);
  }
  std::string bytes = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 50\n"
                      "HEIGHT 1\nPOINTS 50\nDATA binary_compressed\n";
  const std::uint32_t sizes[2] = {static_cast<std::uint32_t>(lzf.size()), 600u};
  bytes.append(reinterpret_cast<const char*>(sizes), 8);
  write_bytes(file("r.pcd"), bytes + lzf);
  const PointCloud c = read_pcd(file("r.pcd"));
  ASSERT_EQ(c.size(), 50u);
  for (const auto& p : c.xyz) ASSERT_EQ(p, Eigen::Vector3f(1.5f, -2.f, 3.f));
}

TEST_F(PcdTest, MissingFile) { expect_error(file("nope.pcd"), "cannot open"); }

TEST_F(PcdTest, EmptyAndNonPcdFiles) {
  write_bytes(file("empty.pcd"), "");
  expect_error(file("empty.pcd"), "empty");
  write_bytes(file("text.pcd"), "hello world\n");
  expect_error(file("text.pcd"), "unknown header keyword 'hello'");
  write_bytes(file("nodata.pcd"), "VERSION 0.7\nFIELDS x y z\n");
  expect_error(file("nodata.pcd"), "no DATA line");
}

TEST_F(PcdTest, TruncatedRealScan) {
  const std::string bytes = read_bytes(kScans + "251371071.pcd");
  write_bytes(file("trunc.pcd"), bytes.substr(0, bytes.size() - 1000));
  expect_error(file("trunc.pcd"), "truncated");
  write_bytes(file("header_only.pcd"), bytes.substr(0, 150));
  expect_error(file("header_only.pcd"), "");
}

TEST_F(PcdTest, InconsistentHeaders) {
  const std::string tail = "WIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3\n";
  write_bytes(file("sizes.pcd"), "FIELDS x y z\nSIZE 4 4\nTYPE F F F\n" + tail);
  expect_error(file("sizes.pcd"), "SIZE");
  write_bytes(file("type.pcd"), "FIELDS x y z\nSIZE 4 4 4\nTYPE F F Q\n" + tail);
  expect_error(file("type.pcd"), "TYPE 'Q'");
  write_bytes(file("f2.pcd"), "FIELDS x y z\nSIZE 4 4 2\nTYPE F F F\n" + tail);
  expect_error(file("f2.pcd"), "unsupported TYPE");
  write_bytes(file("noxyz.pcd"), "FIELDS x y\nSIZE 4 4\nTYPE F F\nWIDTH 1\nPOINTS 1\nDATA ascii\n1 2\n");
  expect_error(file("noxyz.pcd"), "lack x, y or z");
  write_bytes(file("count.pcd"),
              "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 1\nPOINTS 3\nDATA ascii\n");
  expect_error(file("count.pcd"), "POINTS = 3");
  write_bytes(file("neg.pcd"), "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH -2\nDATA ascii\n");
  expect_error(file("neg.pcd"), "line 4: WIDTH");
}

TEST_F(PcdTest, CorruptAsciiBody) {
  const std::string head = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n";
  write_bytes(file("short.pcd"), head + "1 2 3\n");
  expect_error(file("short.pcd"), "truncated");
  write_bytes(file("word.pcd"), head + "1 2 3\n1 two 3\n");
  expect_error(file("word.pcd"), "line 9");
  write_bytes(file("extra.pcd"), head + "1 2 3 4\n1 2 3\n");
  expect_error(file("extra.pcd"), "line 8: more than 3 values");
}

TEST_F(PcdTest, WriteErrors) {
  PointCloud bad = random_cloud(3, false);
  bad.intensity = {1.f};
  EXPECT_THROW(write_pcd(file("bad.pcd"), bad), std::runtime_error);
  EXPECT_THROW(write_pcd((dir_ / "no_such_dir" / "x.pcd").string(), random_cloud(3, false)),
               std::runtime_error);
}
