// Joint alignment (one transform for the swarm) against per-robot alignment, on robots whose
// estimates are each perfectly shaped but placed in the world with different errors.
#include "colrio/eval/evaluation.hpp"

#include "colrio/geometry/so3.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace colrio::eval;
using colrio::io::Trajectory;

namespace {

/// A smooth 3D loop, 10 Hz ground-truth stamps starting at t0.
Trajectory loop(double radius, double t0, double phase) {
  Trajectory t;
  for (int i = 0; i < 400; ++i) {
    const double a = 0.02 * i + phase;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    T.translation() = Eigen::Vector3d(radius * std::cos(a), radius * std::sin(a), 0.5 * std::sin(3 * a));
    t.stamps.push_back(t0 + 0.1 * i);
    t.poses.push_back(T);
  }
  return t;
}

/// Every other pose of `gt` moved by `world_error`, stamped 2 ms late: an estimate at 5 Hz.
Trajectory estimate(const Trajectory& gt, const Similarity3& world_error) {
  Trajectory est;
  for (std::size_t i = 0; i < gt.size(); i += 2) {
    est.stamps.push_back(gt.stamps[i] + 0.002);
    est.poses.push_back(world_error.apply(gt.poses[i]));
  }
  return est;
}

Similarity3 offset(const Eigen::Vector3d& rotation_vector, const Eigen::Vector3d& translation, double scale = 1.0) {
  Similarity3 s;
  s.rotation = colrio::geometry::so3_exp(rotation_vector).toRotationMatrix();
  s.translation = translation;
  s.scale = scale;
  return s;
}

std::vector<RobotTrajectories> two_robots(const Similarity3& error_a, const Similarity3& error_b) {
  std::vector<RobotTrajectories> robots(2);
  robots[0].name = "robot_0";
  robots[0].gt = loop(20.0, 100.0, 0.0);
  robots[0].est = estimate(robots[0].gt, error_a);
  robots[1].name = "robot_1";
  robots[1].gt = loop(12.0, 100.05, 1.0);
  robots[1].est = estimate(robots[1].gt, error_b);
  return robots;
}

}  // namespace

TEST(JointAlignment, DiffersFromPerRobotWhenRobotsDisagree) {
  const auto robots = two_robots(offset({0, 0, 0.2}, {5, -3, 1}), offset({0.05, 0, -0.3}, {-4, 2, 0}));
  EvaluationOptions options;  // SE(3), by time within 10 ms
  const Evaluation separate = evaluate(robots, options);
  ASSERT_EQ(separate.robots.size(), 2u);
  for (const RobotEvaluation& r : separate.robots) {
    EXPECT_EQ(r.association.size(), 200u);
    EXPECT_LT(r.ape.rmse, 1e-9) << r.name;  // each robot is perfect in its own frame
  }
  EXPECT_LT(separate.ape.rmse, 1e-9);
  EXPECT_FALSE(separate.joint_alignment.has_value());

  options.joint = true;
  const Evaluation joint = evaluate(robots, options);
  ASSERT_TRUE(joint.joint_alignment.has_value());
  EXPECT_GT(joint.ape.rmse, 1.0);  // no single transform fits both
  EXPECT_EQ(joint.ape.count, 400u);
  for (const RobotEvaluation& r : joint.robots) {
    EXPECT_GT(r.ape.rmse, 0.1) << r.name;
    ASSERT_TRUE(r.own_ape.has_value());
    EXPECT_LT(r.own_ape->rmse, 1e-9) << r.name;  // own alignment is still reported
  }
  // The joint figure pools both robots' errors under the one transform.
  const double pooled_sse = joint.robots[0].ape.sse + joint.robots[1].ape.sse;
  EXPECT_NEAR(joint.ape.sse, pooled_sse, 1e-9 * pooled_sse);
}

TEST(JointAlignment, AgreesWhenRobotsShareOneWorldFrame) {
  const Similarity3 shared = offset({0.1, -0.2, 0.7}, {30, 10, -2});
  EvaluationOptions options;
  options.joint = true;
  const Evaluation joint = evaluate(two_robots(shared, shared), options);
  EXPECT_LT(joint.ape.rmse, 1e-9);
  // The fitted transform undoes the shared error.
  const Eigen::Matrix4d undo = joint.joint_alignment->matrix() * shared.matrix();
  EXPECT_LT((undo - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(JointAlignment, Sim3FitsOneScaleForTheSwarm) {
  const Similarity3 shared = offset({0, 0, 1.0}, {1, 2, 3}, 0.8);
  EvaluationOptions options;
  options.joint = true;
  options.alignment = AlignmentKind::sim3;
  const Evaluation joint = evaluate(two_robots(shared, shared), options);
  EXPECT_NEAR(joint.joint_alignment->scale, 1.0 / 0.8, 1e-12);
  EXPECT_LT(joint.ape.rmse, 1e-9);
  options.alignment = AlignmentKind::se3;
  EXPECT_GT(evaluate(two_robots(shared, shared), options).ape.rmse, 1.0);
}

TEST(JointAlignment, RobotThatCannotBeAlignedAloneStillCountsJointly) {
  auto robots = two_robots(Similarity3{}, Similarity3{});
  Trajectory line;
  for (int i = 0; i < 50; ++i) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = Eigen::Vector3d(i, 0, 0);
    line.stamps.push_back(100.0 + 0.1 * i);
    line.poses.push_back(T);
  }
  robots[1].gt = line;
  robots[1].est = line;
  EvaluationOptions options;
  try {
    evaluate(robots, options);
    FAIL() << "a straight line alone fixes no rotation";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("robot_1"), std::string::npos) << e.what();
  }
  options.joint = true;
  const Evaluation joint = evaluate(robots, options);
  EXPECT_FALSE(joint.robots[1].own_ape.has_value());
  EXPECT_LT(joint.ape.rmse, 1e-9);
}

TEST(JointAlignment, MatchingProblemsNameTheRobot) {
  auto robots = two_robots(Similarity3{}, Similarity3{});
  EvaluationOptions options;
  options.matching = Matching::index;  // 400 ground-truth poses, 200 estimates
  try {
    evaluate(robots, options);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("robot_0: matching by index"), std::string::npos) << e.what();
  }
  options.matching = Matching::time;
  for (double& t : robots[1].est.stamps) t += 50.0;
  try {
    evaluate(robots, options);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("robot_1: no estimated pose"), std::string::npos) << e.what();
  }
  robots[1].est.stamps.clear();
  EXPECT_THROW(evaluate(robots, options), std::invalid_argument);
  EXPECT_THROW(evaluate({}, options), std::invalid_argument);
}
