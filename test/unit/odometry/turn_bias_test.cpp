// The turn-induced accelerometer bias freedom (turn_bias.hpp) and its use in the IMU factor.
#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Geometry>

#include "colrio/odometry/factors.hpp"
#include "colrio/odometry/turn_bias.hpp"
#include "synthetic_window.hpp"

using namespace colrio;

namespace {
Eigen::Matrix3d rot(double angle, const Eigen::Vector3d& axis) {
  return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
}
}  // namespace

TEST(TurnBias, NoTurnNoFreedom) {
  const Eigen::Matrix3d level = Eigen::Matrix3d::Identity();
  EXPECT_EQ(odometry::turn_bias_covariance(level, Eigen::Matrix3d::Identity(), 0.02).norm(), 0.0);
  // Pitching over a bump or rolling does not turn the heading.
  EXPECT_LT(odometry::turn_bias_covariance(level, rot(0.3, Eigen::Vector3d::UnitY()), 0.02).norm(), 1e-15);
  EXPECT_LT(odometry::turn_bias_covariance(level, rot(0.3, Eigen::Vector3d::UnitX()), 0.02).norm(), 1e-15);
}

TEST(TurnBias, AYawTurnOpensTheHorizontalPlaneOnly) {
  const double sigma = 0.02, turn = 3.14159265358979323846;  // a U-turn
  const Eigen::Matrix3d C =
      odometry::turn_bias_covariance(Eigen::Matrix3d::Identity(), rot(turn, Eigen::Vector3d::UnitZ()), sigma);
  const double expected = (sigma * turn) * (sigma * turn);
  EXPECT_NEAR(C(0, 0), expected, 1e-12);
  EXPECT_NEAR(C(1, 1), expected, 1e-12);
  EXPECT_NEAR(C(2, 2), 0.0, 1e-15);  // the vertical bias is seen against gravity at any heading
  EXPECT_NEAR((C - C.transpose()).norm(), 0.0, 1e-15);
}

TEST(TurnBias, FollowsGravityInATiltedBody) {
  // The body rolled by 90 degrees: the world's vertical is body -y (world z = R^T e_z), and a turn
  // about that axis is a heading change; its freedom lies in the body's x-z plane.
  const Eigen::Matrix3d world_R_body = rot(3.14159265358979323846 / 2, Eigen::Vector3d::UnitX());
  const Eigen::Vector3d up = world_R_body.transpose().col(2);
  const Eigen::Matrix3d C = odometry::turn_bias_covariance(world_R_body, rot(0.5, up), 0.02);
  EXPECT_NEAR((C * up).norm(), 0.0, 1e-15);
  EXPECT_NEAR(C.trace(), 2.0 * std::pow(0.02 * 0.5, 2), 1e-12);
  // A body-frame turn about an axis normal to gravity (here body z) is no heading change.
  EXPECT_LT(odometry::turn_bias_covariance(world_R_body, rot(0.5, Eigen::Vector3d::UnitZ()), 0.02).norm(), 1e-15);
}

TEST(TurnBias, RejectsABadSigma) {
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  EXPECT_THROW(odometry::turn_bias_covariance(I, I, -1.0), std::invalid_argument);
  EXPECT_THROW(odometry::turn_bias_covariance(I, I, std::nan("")), std::invalid_argument);
}

TEST(TurnBias, ImuFactorWeighsTheBiasChangeWithTheAddedCovariance) {
  const test::SyntheticWindow w = test::make_synthetic_window();
  const imu::ImuPreintegrator& pre = w.imu[3];
  const Eigen::Matrix3d extra = odometry::turn_bias_covariance(
      Eigen::Matrix3d::Identity(), rot(1.0, Eigen::Vector3d::UnitZ()), 0.02);
  const odometry::ImuFactor plain(pre), turned(pre, extra);
  // Only the accelerometer bias block changes.
  EXPECT_EQ((plain.sqrt_information.topLeftCorner<12, 12>() - turned.sqrt_information.topLeftCorner<12, 12>()).norm(), 0.0);

  // A bias step between the two keyframes costs its Mahalanobis norm under walk + extra.
  imu::ImuState i = w.truth[3], j = w.truth[4];
  j.bias_a = i.bias_a + Eigen::Vector3d(0.01, -0.005, 0.002);
  const Eigen::VectorXd r_plain = plain.evaluate({&i, &j}, nullptr), r_turned = turned.evaluate({&i, &j}, nullptr);
  const Eigen::Vector3d step = j.bias_a - i.bias_a;
  const Eigen::Matrix3d walk = pre.bias_random_walk_covariance().bottomRightCorner<3, 3>();
  EXPECT_NEAR(r_turned.tail<3>().squaredNorm(), step.dot((walk + extra).inverse() * step),
              1e-9 * r_plain.tail<3>().squaredNorm());
  // The horizontal part of the step becomes cheap, the vertical one stays as expensive.
  const double vertical_cost = step.z() * step.z() / walk(2, 2);
  EXPECT_NEAR(r_turned.tail<3>().squaredNorm(), vertical_cost, 1e-3 * vertical_cost);
  EXPECT_GT(r_plain.tail<3>().squaredNorm(), 10.0 * vertical_cost);
  EXPECT_NEAR((r_turned.head<12>() - r_plain.head<12>()).norm(), 0.0, 1e-12);
}

TEST(TurnBias, ImuFactorRejectsAnInvalidExtraCovariance) {
  const test::SyntheticWindow w = test::make_synthetic_window();
  Eigen::Matrix3d asymmetric = Eigen::Matrix3d::Zero();
  asymmetric(0, 1) = 1e-4;
  EXPECT_THROW(odometry::ImuFactor(w.imu[3], asymmetric), std::invalid_argument);
  EXPECT_THROW(odometry::ImuFactor(w.imu[3], -1e-4 * Eigen::Matrix3d::Identity()), std::invalid_argument);
  Eigen::Matrix3d nan = Eigen::Matrix3d::Zero();
  nan(2, 2) = std::nan("");
  EXPECT_THROW(odometry::ImuFactor(w.imu[3], nan), std::invalid_argument);
}
