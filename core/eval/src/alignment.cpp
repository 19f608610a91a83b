#include "colrio/eval/alignment.hpp"

#include <Eigen/SVD>

#include <stdexcept>

namespace colrio::eval {

std::string to_string(AlignmentKind kind) {
  switch (kind) {
    case AlignmentKind::none: return "none";
    case AlignmentKind::se3: return "se3";
    case AlignmentKind::sim3: return "sim3";
  }
  return "unknown";
}

AlignmentKind parse_alignment_kind(const std::string& text) {
  if (text == "none") return AlignmentKind::none;
  if (text == "se3") return AlignmentKind::se3;
  if (text == "sim3") return AlignmentKind::sim3;
  throw std::invalid_argument("unknown alignment '" + text + "' (expected none, se3 or sim3)");
}

Eigen::Isometry3d Similarity3::apply(const Eigen::Isometry3d& pose) const {
  Eigen::Isometry3d moved;
  moved.matrix().setIdentity();
  moved.linear() = rotation * pose.linear();
  moved.translation() = apply(Eigen::Vector3d(pose.translation()));
  return moved;
}

Eigen::Matrix4d Similarity3::matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = scale * rotation;
  m.topRightCorner<3, 1>() = translation;
  return m;
}

Similarity3 umeyama(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target, bool with_scale) {
  if (source.cols() != target.cols()) {
    throw std::invalid_argument("umeyama: " + std::to_string(source.cols()) + " source points but " +
                                std::to_string(target.cols()) + " target points");
  }
  const Eigen::Index n = source.cols();
  if (n < 3) {
    throw std::invalid_argument("umeyama: need at least 3 corresponding points, got " + std::to_string(n));
  }
  // Extended precision, so that the rotation comes out orthonormal to the last bit of a double. On
  // long trajectories that matters: far from the origin a rotation whose scale is off by 2e-16
  // moves the sum of squared errors by 1e-9 (KITTI 00, 4541 poses, a few hundred metres).
  using Real = long double;
  using Vector3r = Eigen::Matrix<Real, 3, 1>;
  using Matrix3r = Eigen::Matrix<Real, 3, 3>;
  Vector3r source_mean = Vector3r::Zero();
  Vector3r target_mean = Vector3r::Zero();
  for (Eigen::Index i = 0; i < n; ++i) {
    source_mean += source.col(i).cast<Real>();
    target_mean += target.col(i).cast<Real>();
  }
  source_mean /= static_cast<Real>(n);
  target_mean /= static_cast<Real>(n);
  Real source_variance = 0;
  Matrix3r covariance = Matrix3r::Zero();
  for (Eigen::Index i = 0; i < n; ++i) {
    const Vector3r x = source.col(i).cast<Real>() - source_mean;
    const Vector3r y = target.col(i).cast<Real>() - target_mean;
    source_variance += x.squaredNorm();
    covariance += y * x.transpose();
  }
  source_variance /= static_cast<Real>(n);
  covariance /= static_cast<Real>(n);

  const Eigen::JacobiSVD<Matrix3r> svd(covariance, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Vector3r d = svd.singularValues();
  // Rank 2 (a planar trajectory) still fixes the rotation; rank 1 or 0 does not. The threshold is
  // relative so that it does not depend on the units of the trajectory.
  if (!(d(0) > 0) || d(1) <= Real(1e-12) * d(0)) {
    throw std::invalid_argument("umeyama: points are collinear or coincident, the rotation is undetermined");
  }
  Vector3r s = Vector3r::Ones();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) s(2) = -1;  // no reflection

  const Matrix3r rotation = svd.matrixU() * s.asDiagonal() * svd.matrixV().transpose();
  const Real scale = with_scale ? d.dot(s) / source_variance : Real(1);
  Similarity3 result;
  result.rotation = rotation.cast<double>();
  result.scale = static_cast<double>(scale);
  result.translation = (target_mean - scale * (rotation * source_mean)).cast<double>();
  return result;
}

Similarity3 fit_alignment(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target, AlignmentKind kind) {
  switch (kind) {
    case AlignmentKind::none: return Similarity3{};
    case AlignmentKind::se3: return umeyama(source, target, false);
    case AlignmentKind::sim3: return umeyama(source, target, true);
  }
  throw std::invalid_argument("fit_alignment: unknown alignment kind");
}

}  // namespace colrio::eval
