#pragma once
// Least-squares alignment of an estimated trajectory onto ground truth (Umeyama 1991), the same
// closed form evo uses: target ~= scale * R * source + t over corresponding positions.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <string>

namespace colrio::eval {

/// Which transform is fitted before errors are measured.
enum class AlignmentKind {
  none,  ///< errors in the frames as given
  se3,   ///< rotation and translation
  sim3,  ///< rotation, translation and one scale (monocular estimates)
};

/// "none", "se3", "sim3"; parse throws std::invalid_argument naming the bad value.
std::string to_string(AlignmentKind kind);
AlignmentKind parse_alignment_kind(const std::string& text);

/// x -> scale * rotation * x + translation.
struct Similarity3 {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  double scale = 1.0;

  Eigen::Vector3d apply(const Eigen::Vector3d& point) const { return scale * (rotation * point) + translation; }
  /// Moves a pose into the target frame: the rotation turns, the position is mapped as a point.
  Eigen::Isometry3d apply(const Eigen::Isometry3d& pose) const;
  Eigen::Matrix4d matrix() const;
};

/// The similarity (or rigid transform when !with_scale) minimising
/// sum_i |target_i - (scale * R * source_i + t)|^2. Columns are corresponding points.
/// Throws std::invalid_argument on size mismatch, fewer than 3 points, or points that span less
/// than a plane (collinear or coincident): the rotation would not be determined.
Similarity3 umeyama(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target, bool with_scale);

/// The transform of the requested kind; identity for AlignmentKind::none.
Similarity3 fit_alignment(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target, AlignmentKind kind);

}  // namespace colrio::eval
