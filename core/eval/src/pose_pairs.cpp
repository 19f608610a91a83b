#include "colrio/eval/pose_pairs.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace colrio::eval {

PosePairs pair_poses(const io::Trajectory& gt, const io::Trajectory& est, const Association& association) {
  if (association.gt.size() != association.est.size()) {
    throw std::invalid_argument("association has unequal index lists");
  }
  PosePairs pairs;
  pairs.gt.reserve(association.size());
  pairs.est.reserve(association.size());
  for (std::size_t k = 0; k < association.size(); ++k) {
    const std::size_t g = association.gt[k];
    const std::size_t e = association.est[k];
    if (g >= gt.size() || e >= est.size()) {
      throw std::out_of_range("association pair " + std::to_string(k) + " (" + std::to_string(g) + ", " +
                              std::to_string(e) + ") is outside the trajectories");
    }
    pairs.gt.push_back(gt.poses[g]);
    pairs.est.push_back(est.poses[e]);
    if (gt.has_stamps()) pairs.stamps.push_back(gt.stamps.at(g));
  }
  return pairs;
}

Eigen::Matrix3Xd positions(const std::vector<Eigen::Isometry3d>& poses) {
  Eigen::Matrix3Xd p(3, static_cast<Eigen::Index>(poses.size()));
  for (std::size_t i = 0; i < poses.size(); ++i) p.col(static_cast<Eigen::Index>(i)) = poses[i].translation();
  return p;
}

PosePairs aligned(const PosePairs& pairs, const Similarity3& alignment) {
  PosePairs moved = pairs;
  for (Eigen::Isometry3d& pose : moved.est) pose = alignment.apply(pose);
  return moved;
}

std::vector<double> travelled_distances(const std::vector<Eigen::Isometry3d>& poses) {
  std::vector<double> distance(poses.size(), 0.0);
  for (std::size_t i = 1; i < poses.size(); ++i) {
    distance[i] = distance[i - 1] + (poses[i].translation() - poses[i - 1].translation()).norm();
  }
  return distance;
}

double rotation_angle(const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond q(R);
  return 2.0 * std::atan2(q.vec().norm(), std::abs(q.w()));
}

}  // namespace colrio::eval
