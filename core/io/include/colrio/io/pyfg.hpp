#pragma once
// PyFG factor graphs (the text format of MarineRoboticsGroup/cora), 2D records only:
//   VERTEX_SE2  time name x y theta             pose variable (in the TIERS data: its true pose)
//   VERTEX_XY   name x y                         landmark (e.g. a fixed UWB anchor)
//   EDGE_SE2    time from to dx dy dtheta  cxx cxy cxt cyy cyt ctt   relative pose with COVARIANCE
//   EDGE_RANGE  time from to range variance      distance between two variables' positions
// Names are strings such as "A100" (robot letter, then index) or "L0".
#include <iosfwd>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace colrio::io {

struct PyfgPose {
  double time = 0.0;
  std::string name;
  Eigen::Vector3d xytheta = Eigen::Vector3d::Zero();
};

struct PyfgLandmark {
  std::string name;
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
};

struct PyfgRelativePose {
  double time = 0.0;
  std::string from, to;
  Eigen::Vector3d measurement = Eigen::Vector3d::Zero();  ///< (dx, dy, dtheta) of to in from's frame
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();  ///< (x, y, theta) order
};

struct PyfgRange {
  double time = 0.0;
  std::string from, to;
  double range = 0.0;     ///< m
  double variance = 0.0;  ///< m^2
};

struct PyfgGraph {
  std::vector<PyfgPose> poses;
  std::vector<PyfgLandmark> landmarks;
  std::vector<PyfgRelativePose> relative_poses;
  std::vector<PyfgRange> ranges;
};

/// Throws std::runtime_error naming the file, the line and the problem (unknown record, missing or
/// non-numeric fields, NaN, non-positive-definite covariance, non-positive variance, negative range,
/// duplicate variable, reference to an unknown variable).
PyfgGraph read_pyfg(const std::string& path);
PyfgGraph parse_pyfg(std::istream& in, const std::string& name);

}  // namespace colrio::io
