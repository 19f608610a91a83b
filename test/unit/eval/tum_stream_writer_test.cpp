// TumStreamWriter: a trajectory written as it comes, in time order within its window.
#include "colrio/io/tum_stream_writer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>

#include <unistd.h>

#include "colrio/io/trajectory.hpp"

namespace {

std::filesystem::path temp(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("colrio_tum_stream_" + std::to_string(::getpid()) + "_" + name);
}

Eigen::Isometry3d at(double x) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation().x() = x;
  T.linear() = Eigen::AngleAxisd(0.1 * x, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return T;
}

}  // namespace

TEST(TumStreamWriter, WritesInTimeOrderWithinTheWindowAndKeepsTheLaterOfTwoAtOneStamp) {
  const auto path = temp("order.tum");
  colrio::io::TumStreamWriter writer(path.string(), 1.0);
  // IMU-rate poses, a frame pose published 0.03 s after the IMU passed its stamp, and a frame at
  // a stamp an IMU pose already had (the frame's pose replaces it).
  for (int k = 0; k <= 300; ++k) {
    const double t = 0.005 * k;
    if (k % 20 == 6) writer.add(0.005 * (k - 6) + 0.001, at(100.0 + k));  // a frame, 30 ms late
    writer.add(t, at(t));
    if (k == 100) writer.add(t, at(-1.0));  // the frame at this IMU sample's stamp
  }
  EXPECT_GT(writer.written(), 0u) << "written as it goes, not held to the end";
  writer.close();
  const colrio::io::Trajectory read = colrio::io::read_tum(path.string());  // throws unless stamps increase
  EXPECT_EQ(read.size(), 301u + 15u);
  for (std::size_t i = 0; i < read.size(); ++i) {
    if (std::abs(read.stamps[i] - 0.5) < 1e-9) {
      EXPECT_NEAR(read.poses[i].translation().x(), -1.0, 1e-12);
    }
  }
  EXPECT_EQ(writer.late(), 0u);
  std::filesystem::remove(path);
}

TEST(TumStreamWriter, APoseOlderThanTheWrittenOnesIsCountedNotWritten) {
  const auto path = temp("late.tum");
  colrio::io::TumStreamWriter writer(path.string(), 0.1);
  for (int k = 0; k < 100; ++k) writer.add(0.01 * k, at(k));
  writer.add(0.2, at(0.0));  // the window has written it by now
  writer.add(std::numeric_limits<double>::quiet_NaN(), at(0.0));
  writer.close();
  EXPECT_EQ(writer.late(), 2u);
  EXPECT_EQ(colrio::io::read_tum(path.string()).size(), 100u);
  std::filesystem::remove(path);
}

TEST(TumStreamWriter, AFileThatCannotBeOpenedIsNamed) {
  try {
    colrio::io::TumStreamWriter writer("/nonexistent/dir/world.tum", 1.0);
    FAIL() << "no error";
  } catch (const colrio::io::TrajectoryError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/world.tum"), std::string::npos) << e.what();
  }
}
