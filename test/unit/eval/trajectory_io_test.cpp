#include "colrio/io/trajectory.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <random>
#include <sstream>

#include <unistd.h>

using colrio::io::Trajectory;
using colrio::io::TrajectoryError;

namespace {

Trajectory random_trajectory(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-100.0, 100.0);
  std::normal_distribution<double> g(0.0, 1.0);
  Trajectory t;
  double stamp = 1.6e9 + u(rng);
  for (std::size_t i = 0; i < n; ++i) {
    stamp += 0.1 + 1e-3 * std::abs(u(rng));
    Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
    q.normalize();
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = q.toRotationMatrix();
    T.translation() = Eigen::Vector3d(u(rng), u(rng), u(rng)) / 3.0;  // non-terminating decimals
    t.stamps.push_back(stamp);
    t.poses.push_back(T);
  }
  return t;
}

// Parses `text` with `read` and returns the error message, failing the test if none is thrown.
template <typename Reader>
std::string error_of(Reader read, const std::string& text, std::size_t expected_line) {
  std::istringstream in(text);
  try {
    read(in, "traj.txt");
  } catch (const TrajectoryError& e) {
    EXPECT_EQ(e.line(), expected_line) << e.what();
    EXPECT_EQ(e.file(), "traj.txt");
    return e.what();
  }
  ADD_FAILURE() << "no error for:\n" << text;
  return {};
}

Trajectory tum(std::istream& in, const std::string& name) { return colrio::io::read_tum(in, name); }
Trajectory kitti(std::istream& in, const std::string& name) { return colrio::io::read_kitti(in, name); }

const char* kIdentityKitti = "1 0 0 0 0 1 0 0 0 0 1 0\n";

}  // namespace

TEST(TrajectoryIo, TumRoundTripIsExact) {
  const Trajectory original = random_trajectory(200, 7);
  std::stringstream file;
  colrio::io::write_tum(file, original);
  const Trajectory read = colrio::io::read_tum(file, "memory");
  ASSERT_EQ(read.size(), original.size());
  for (std::size_t i = 0; i < original.size(); ++i) {
    EXPECT_EQ(read.stamps[i], original.stamps[i]) << i;  // bit for bit
    EXPECT_EQ(read.poses[i].translation(), original.poses[i].translation()) << i;
    // The rotation goes through a quaternion: equal up to a few ulps of the conversion.
    EXPECT_LT((read.poses[i].linear() - original.poses[i].linear()).cwiseAbs().maxCoeff(), 4e-15) << i;
  }
  // A second round trip does not drift: the quaternion of a read-back rotation is stable.
  std::stringstream again;
  colrio::io::write_tum(again, read);
  const Trajectory reread = colrio::io::read_tum(again, "memory");
  for (std::size_t i = 0; i < original.size(); ++i) {
    EXPECT_EQ(reread.stamps[i], original.stamps[i]);
    EXPECT_LT((reread.poses[i].linear() - original.poses[i].linear()).cwiseAbs().maxCoeff(), 4e-15) << i;
  }
}

TEST(TrajectoryIo, TumFileRoundTrip) {
  const Trajectory original = random_trajectory(20, 3);
  const std::string path =
      (std::filesystem::temp_directory_path() / ("colrio_eval_rt_" + std::to_string(::getpid()) + ".tum")).string();
  colrio::io::write_tum(path, original);
  const Trajectory read = colrio::io::read_tum(path);
  std::remove(path.c_str());
  ASSERT_EQ(read.size(), original.size());
  EXPECT_EQ(read.stamps, original.stamps);
  for (std::size_t i = 0; i < original.size(); ++i) {
    EXPECT_EQ(read.poses[i].translation(), original.poses[i].translation());
  }
}

TEST(TrajectoryIo, KittiRoundTripIsBitExact) {
  Trajectory original = random_trajectory(100, 11);
  original.stamps.clear();
  std::stringstream file;
  colrio::io::write_kitti(file, original);
  const Trajectory read = colrio::io::read_kitti(file, "memory");
  ASSERT_EQ(read.size(), original.size());
  EXPECT_FALSE(read.has_stamps());
  for (std::size_t i = 0; i < original.size(); ++i) {
    EXPECT_EQ(read.poses[i].matrix(), original.poses[i].matrix()) << i;
  }
}

TEST(TrajectoryIo, TumAcceptsCommentsBlankLinesAndTabs) {
  std::istringstream in(
      "# timestamp tx ty tz qx qy qz qw\n"
      "\n"
      "1.0 1 2 3 0 0 0 1   # trailing comment\n"
      "2.0\t4 5 6 0 0 0.7071067811865476 0.7071067811865476\r\n");
  const Trajectory t = colrio::io::read_tum(in, "x");
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t.stamps[1], 2.0);
  EXPECT_EQ(t.poses[0].translation(), Eigen::Vector3d(1, 2, 3));
  EXPECT_NEAR((t.poses[1].linear() * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(), 0.0, 1e-15);
}

TEST(TrajectoryIo, TumErrorsNameTheLine) {
  const std::string good = "# header\n1 0 0 0 0 0 0 1\n";
  EXPECT_NE(error_of(tum, good + "2 0 0 0 0 0 1\n", 3).find("expected 8 fields"), std::string::npos);
  EXPECT_NE(error_of(tum, good + "2 0 0 0 0 0 0 1 9\n", 3).find("found 9"), std::string::npos);
  EXPECT_NE(error_of(tum, good + "2 0 nan 0 0 0 0 1\n", 3).find("field 3 is NaN or infinite"), std::string::npos);
  EXPECT_NE(error_of(tum, good + "2 0 0 inf 0 0 0 1\n", 3).find("NaN or infinite"), std::string::npos);
  EXPECT_NE(error_of(tum, good + "2 0 0 0 0 0 0 x1\n", 3).find("'x1' is not a number"), std::string::npos);
  EXPECT_NE(error_of(tum, good + "2 0 0 0 0 0 0 1e999\n", 3).find("out of range"), std::string::npos);
  EXPECT_NE(error_of(tum, good + "2 0 0 0 0 0 0 1.1\n", 3).find("quaternion norm"), std::string::npos);
  EXPECT_NE(error_of(tum, good + "\n1 0 0 0 0 0 0 1\n", 4).find("not greater than 1 on line 2"), std::string::npos);
  EXPECT_NE(error_of(tum, good + "0.5 0 0 0 0 0 0 1\n", 3).find("timestamp 0.5"), std::string::npos);
  const std::string message = error_of(tum, good + "2 0 0 0 0 0 1\n", 3);
  EXPECT_EQ(message.rfind("traj.txt:3: ", 0), 0u) << message;
}

TEST(TrajectoryIo, TumToleratesRoundedQuaternions) {
  // Six-digit quaternions are a little off unit length; they are normalised, not rejected.
  std::istringstream in("1 0 0 0 0.707107 0 0 0.707107\n");
  const Trajectory t = colrio::io::read_tum(in, "x");
  EXPECT_NEAR(Eigen::Quaterniond(t.poses[0].linear()).norm(), 1.0, 1e-15);
  EXPECT_NEAR((t.poses[0].linear().transpose() * t.poses[0].linear() - Eigen::Matrix3d::Identity()).norm(), 0.0,
              1e-15);
}

TEST(TrajectoryIo, KittiErrorsNameTheLine) {
  const std::string good = std::string(kIdentityKitti) + kIdentityKitti;
  EXPECT_NE(error_of(kitti, good + "1 0 0 0 0 1 0 0 0 0 1\n", 3).find("expected 12 fields"), std::string::npos);
  EXPECT_NE(error_of(kitti, good + "1 0 0 0 0 1 0 0 0 0 1 -nan\n", 3).find("field 12 is NaN"), std::string::npos);
  EXPECT_NE(error_of(kitti, good + "2 0 0 0 0 1 0 0 0 0 1 0\n", 3).find("not orthonormal"), std::string::npos);
  EXPECT_NE(error_of(kitti, good + "-1 0 0 0 0 1 0 0 0 0 1 0\n", 3).find("reflection"), std::string::npos);
  EXPECT_NE(error_of(kitti, "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n", 1).find("found 16"), std::string::npos);
}

TEST(TrajectoryIo, MissingFileIsNamed) {
  try {
    colrio::io::read_tum("/nonexistent/colrio/robot_0.tum");
    FAIL() << "no error";
  } catch (const TrajectoryError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/colrio/robot_0.tum"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("cannot open"), std::string::npos);
  }
}

TEST(TrajectoryIo, WriteTumRejectsWhatItCouldNotReadBack) {
  Trajectory t = random_trajectory(3, 1);
  t.stamps.pop_back();
  std::ostringstream out;
  EXPECT_THROW(colrio::io::write_tum(out, t), TrajectoryError);
  t = random_trajectory(3, 1);
  t.stamps[2] = t.stamps[1];
  EXPECT_THROW(colrio::io::write_tum(out, t), TrajectoryError);
  EXPECT_TRUE(out.str().empty());
}

TEST(TrajectoryIo, ReadsSharedKittiData) {
  const Trajectory gt = colrio::io::read_kitti(COLRIO_SHARED_DATA "/trajectories/KITTI_00_gt.txt");
  const Trajectory est = colrio::io::read_kitti(COLRIO_SHARED_DATA "/trajectories/KITTI_00_ORB.txt");
  EXPECT_EQ(gt.size(), 4541u);
  EXPECT_EQ(est.size(), 4541u);
  EXPECT_DOUBLE_EQ(gt.poses[1].translation().z(), 8.586941e-01);
}
