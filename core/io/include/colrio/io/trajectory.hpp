#pragma once
// Trajectory files in the two formats evo reads:
// - TUM: one pose a line, "t x y z qx qy qz qw" (Hamilton quaternion, scalar last), '#' starts a
//   comment, timestamps strictly increasing;
// - KITTI: one pose a line, the 12 numbers of the 3x4 matrix [R | t] row by row, no timestamps.
// Readers validate every line and throw TrajectoryError naming the file, the line and the problem.
// Writers use the shortest decimal form that reads back to the same double, so stamps, translations
// and KITTI matrices survive a write/read round trip bit for bit (TUM rotations pass through a
// quaternion and come back within a few ulps).
#include <Eigen/Geometry>

#include <cstddef>
#include <iosfwd>
#include <stdexcept>
#include <string>
#include <vector>

namespace colrio::io {

/// A sequence of poses T_world_body. `stamps` has one entry per pose, or is empty (KITTI files).
struct Trajectory {
  std::vector<double> stamps;
  std::vector<Eigen::Isometry3d> poses;

  std::size_t size() const { return poses.size(); }
  bool empty() const { return poses.empty(); }
  bool has_stamps() const { return !stamps.empty(); }
};

/// A malformed trajectory file. what() reads "FILE:LINE: problem"; line is 0 when the problem is
/// not tied to a line (file missing, write failure).
class TrajectoryError : public std::runtime_error {
 public:
  TrajectoryError(const std::string& file, std::size_t line, const std::string& problem);
  const std::string& file() const { return file_; }
  std::size_t line() const { return line_; }

 private:
  std::string file_;
  std::size_t line_;
};

/// How far a TUM quaternion's norm may be from 1 before the line is rejected. Files written with
/// few digits are off by ~1e-6; anything beyond this is a corrupt line, not rounding.
inline constexpr double kQuaternionNormTolerance = 1e-3;
/// How far R^T R of a KITTI rotation block may be from identity (max abs entry), same reasoning.
inline constexpr double kRotationOrthonormalityTolerance = 1e-3;

/// Reads a TUM trajectory; `name` is the file name used in error messages.
Trajectory read_tum(std::istream& in, const std::string& name);
Trajectory read_tum(const std::string& path);
/// Writes a TUM trajectory; throws TrajectoryError when `trajectory` has no stamp per pose.
void write_tum(std::ostream& out, const Trajectory& trajectory);
void write_tum(const std::string& path, const Trajectory& trajectory);
/// One TUM line: stamp x y z qx qy qz qw (the quaternion normalised, qw >= 0).
void write_tum_pose(std::ostream& out, double stamp, const Eigen::Isometry3d& pose);

/// Reads a KITTI trajectory (stamps stay empty); the rotation block is kept as written.
Trajectory read_kitti(std::istream& in, const std::string& name);
Trajectory read_kitti(const std::string& path);
/// Writes a KITTI trajectory (stamps, if any, are not written).
void write_kitti(std::ostream& out, const Trajectory& trajectory);
void write_kitti(const std::string& path, const Trajectory& trajectory);

}  // namespace colrio::io
