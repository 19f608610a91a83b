#pragma once
// Associated poses laid out side by side, and the small geometric helpers the metrics share.
#include "colrio/eval/alignment.hpp"
#include "colrio/eval/association.hpp"
#include "colrio/io/trajectory.hpp"

#include <Eigen/Geometry>

#include <vector>

namespace colrio::eval {

/// gt[k] and est[k] are the same instant. stamps[k] is the ground-truth stamp (empty when the
/// ground truth has none, e.g. KITTI).
struct PosePairs {
  std::vector<Eigen::Isometry3d> gt;
  std::vector<Eigen::Isometry3d> est;
  std::vector<double> stamps;

  std::size_t size() const { return gt.size(); }
};

/// Picks the associated poses; throws std::out_of_range for an index past either trajectory.
PosePairs pair_poses(const io::Trajectory& gt, const io::Trajectory& est, const Association& association);

/// Positions as columns, the layout umeyama() takes.
Eigen::Matrix3Xd positions(const std::vector<Eigen::Isometry3d>& poses);

/// The same pairs with every estimate moved by `alignment`.
PosePairs aligned(const PosePairs& pairs, const Similarity3& alignment);

/// Distance travelled from the first pose to each pose along the polyline of positions.
std::vector<double> travelled_distances(const std::vector<Eigen::Isometry3d>& poses);

/// Rotation angle of R in radians, [0, pi]; accurate for small angles (atan2 of a quaternion), and
/// tolerant of the slightly non-orthonormal matrices of files written with few digits.
double rotation_angle(const Eigen::Matrix3d& R);

}  // namespace colrio::eval
