#include "colrio/backend/factors.hpp"

namespace colrio::backend {

using geometry::hat;
using geometry::so3_exp;
using geometry::so3_log;
using geometry::so3_right_jacobian_inverse;

Eigen::Isometry3d retract(const Eigen::Isometry3d& X, const Vector6d& d) {
  Eigen::Isometry3d out;
  out.linear() = X.linear() * so3_exp(d.head<3>()).toRotationMatrix();
  out.translation() = X.translation() + d.tail<3>();
  out.makeAffine();
  return out;
}

Vector6d BetweenFactor::error(const Eigen::Isometry3d& Xi, const Eigen::Isometry3d& Xj, Matrix6d* J_i,
                              Matrix6d* J_j) const {
  const Eigen::Matrix3d Ri = Xi.linear();
  const Eigen::Matrix3d Rj = Xj.linear();
  const Eigen::Matrix3d RzT = measured.linear().transpose();
  const Eigen::Vector3d d_world = Xj.translation() - Xi.translation();
  const Eigen::Vector3d d_i = Ri.transpose() * d_world;  // t_j in frame i
  const Eigen::Matrix3d R_err = RzT * Ri.transpose() * Rj;
  Vector6d e;
  e.head<3>() = so3_log(R_err);
  e.tail<3>() = RzT * (d_i - measured.translation());
  if (J_i || J_j) {
    const Eigen::Matrix3d Jr_inv = so3_right_jacobian_inverse(e.head<3>());
    const Eigen::Matrix3d RzT_RiT = RzT * Ri.transpose();
    if (J_i) {
      // R_i Exp(a): R_err -> R_err Exp(-R_j^T R_i a); R_i^T d -> Exp(-a) R_i^T d = R_i^T d + hat(R_i^T d) a.
      J_i->topLeftCorner<3, 3>() = -Jr_inv * Rj.transpose() * Ri;
      J_i->topRightCorner<3, 3>().setZero();
      J_i->bottomLeftCorner<3, 3>() = RzT * hat(d_i);
      J_i->bottomRightCorner<3, 3>() = -RzT_RiT;
    }
    if (J_j) {
      J_j->topLeftCorner<3, 3>() = Jr_inv;
      J_j->topRightCorner<3, 3>().setZero();
      J_j->bottomLeftCorner<3, 3>().setZero();
      J_j->bottomRightCorner<3, 3>() = RzT_RiT;
    }
  }
  return e;
}

Vector6d PriorFactor::error(const Eigen::Isometry3d& X, Matrix6d* J) const {
  const Eigen::Matrix3d RpT = measured.linear().transpose();
  Vector6d e;
  e.head<3>() = so3_log(Eigen::Matrix3d(RpT * X.linear()));
  e.tail<3>() = RpT * (X.translation() - measured.translation());
  if (J) {
    J->setZero();
    J->topLeftCorner<3, 3>() = so3_right_jacobian_inverse(e.head<3>());
    J->bottomRightCorner<3, 3>() = RpT;
  }
  return e;
}

double RangeFactor::error(const Eigen::Isometry3d& Xi, const Eigen::Isometry3d& Xj, double b,
                          Eigen::Matrix<double, 1, 6>* J_i, Eigen::Matrix<double, 1, 6>* J_j) const {
  const Eigen::Vector3d pi = Xi * arm_from;
  const Eigen::Vector3d pj = Xj * arm_to;
  const Eigen::Vector3d diff = pj - pi;
  const double distance = diff.norm();
  if (J_i || J_j) {
    // d|diff| = u' d(diff); a point R a + t moves by -R hat(a) d_rot + d_trans.
    const Eigen::RowVector3d u = distance > 1e-12 ? Eigen::RowVector3d(diff.transpose() / distance)
                                                  : Eigen::RowVector3d::Zero();
    if (J_i) {
      J_i->head<3>() = u * Xi.linear() * hat(arm_from);
      J_i->tail<3>() = -u;
    }
    if (J_j) {
      J_j->head<3>() = -u * Xj.linear() * hat(arm_to);
      J_j->tail<3>() = u;
    }
  }
  return distance + b - range;
}

}  // namespace colrio::backend
