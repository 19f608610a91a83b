// Factor residuals and their tangent Jacobians against numerical differentiation, residuals at
// the truth, and the square-root information of degenerate inputs.
#include <gtest/gtest.h>

#include <cmath>

#include "colrio/odometry/factors.hpp"
#include "colrio/odometry/factor_graph.hpp"
#include "colrio/odometry/information.hpp"
#include "synthetic_window.hpp"

using namespace colrio;
using odometry::Vector15d;

namespace {

// Central differences of evaluate() in each state's tangent, compared column by column.
template <class Factor>
void expect_jacobians_match(const Factor& factor, std::vector<imu::ImuState> states, const char* name) {
  odometry::StateRefs refs;
  for (const auto& s : states) refs.push_back(&s);
  odometry::Jacobians J;
  const Eigen::VectorXd r = factor.evaluate(refs, &J);
  ASSERT_EQ(J.size(), states.size()) << name;
  const double h = 1e-6;
  for (std::size_t k = 0; k < states.size(); ++k) {
    ASSERT_EQ(J[k].rows(), r.size()) << name;
    ASSERT_EQ(J[k].cols(), 15) << name;
    for (int d = 0; d < 15; ++d) {
      Vector15d delta = Vector15d::Zero();
      delta[d] = h;
      std::vector<imu::ImuState> plus = states, minus = states;
      plus[k] = odometry::retract(states[k], delta);
      minus[k] = odometry::retract(states[k], -delta);
      odometry::StateRefs rp, rm;
      for (std::size_t a = 0; a < states.size(); ++a) {
        rp.push_back(&plus[a]);
        rm.push_back(&minus[a]);
      }
      const Eigen::VectorXd numeric = (factor.evaluate(rp, nullptr) - factor.evaluate(rm, nullptr)) / (2 * h);
      const double scale = std::max(1.0, J[k].col(d).norm());
      EXPECT_LT((numeric - J[k].col(d)).norm(), 1e-5 * scale)
          << name << ": state " << k << " tangent " << d << "\nnumeric " << numeric.transpose() << "\nanalytic "
          << J[k].col(d).transpose();
    }
  }
}

// States away from the measurements, so that every residual (and Jr^-1 of it) is non-trivial.
std::vector<imu::ImuState> perturbed(const std::vector<imu::ImuState>& truth, std::uint64_t seed) {
  sim::Rng rng(seed);
  std::vector<imu::ImuState> out;
  for (const auto& s : truth) {
    Vector15d d;
    for (int i = 0; i < 15; ++i) d[i] = rng.normal(i < 3 ? 0.05 : i < 9 ? 0.2 : 0.01);
    out.push_back(odometry::retract(s, d));
  }
  return out;
}

// A marginal prior of `rows` random rows on two states, linearised at a and b.
odometry::MarginalPrior random_marginal_prior(const imu::ImuState& a, const imu::ImuState& b, int rows,
                                              std::uint64_t seed) {
  odometry::MarginalPrior prior;
  prior.linearisation = {a, b};
  sim::Rng rng(seed);
  prior.J.resize(rows, 30);
  prior.r0.resize(rows);
  for (int i = 0; i < rows; ++i) {
    prior.r0[i] = rng.normal();
    for (int j = 0; j < 30; ++j) prior.J(i, j) = rng.normal();
  }
  return prior;
}

}  // namespace

TEST(Factors, ImuFactorJacobiansMatchNumerical) {
  const test::SyntheticWindow w = test::make_synthetic_window();
  const odometry::ImuFactor factor(w.imu[3]);
  const auto x = perturbed({w.truth[3], w.truth[4]}, 1);
  expect_jacobians_match(factor, x, "imu");
}

TEST(Factors, PoseFactorJacobiansMatchNumerical) {
  const test::SyntheticWindow w = test::make_synthetic_window();
  expect_jacobians_match(odometry::PoseFactor{w.absolute[2]}, perturbed({w.truth[2]}, 2), "pose");
  expect_jacobians_match(odometry::RelativePoseFactor{w.relative[2]}, perturbed({w.truth[2], w.truth[3]}, 3),
                         "relative pose");
  expect_jacobians_match(w.prior, perturbed({w.truth[0]}, 4), "state prior");
}

TEST(Factors, MarginalPriorJacobiansMatchNumerical) {
  const test::SyntheticWindow w = test::make_synthetic_window();
  const odometry::MarginalPrior prior = random_marginal_prior(w.truth[1], w.truth[2], 20, 9);
  expect_jacobians_match(prior, perturbed({w.truth[1], w.truth[2]}, 5), "marginal prior");
  // At the linearisation point the residual is r0.
  const odometry::StateRefs at_lin = {&prior.linearisation[0], &prior.linearisation[1]};
  EXPECT_LT((prior.evaluate(at_lin, nullptr) - prior.r0).norm(), 1e-12);
}

TEST(Factors, ResidualsAtTheTruthAreNoiseSized) {
  // The measurements are drawn around the truth, so the whitened residuals at the truth are
  // standard normal per component: the sum of squares over many factors is near its dimension.
  const test::SyntheticWindow w = test::make_synthetic_window({40});
  double imu_chi2 = 0.0, pose_chi2 = 0.0;
  int imu_dim = 0, pose_dim = 0;
  for (std::size_t k = 0; k + 1 < w.truth.size(); ++k) {
    const odometry::ImuFactor f(w.imu[k]);
    imu_chi2 += f.evaluate({&w.truth[k], &w.truth[k + 1]}, nullptr).squaredNorm();
    imu_dim += 15;
    pose_chi2 += odometry::RelativePoseFactor{w.relative[k]}.evaluate({&w.truth[k], &w.truth[k + 1]}, nullptr).squaredNorm();
    pose_dim += 6;
  }
  EXPECT_NEAR(imu_chi2 / imu_dim, 1.0, 0.35) << "IMU factors: covariance matches the simulated noise";
  EXPECT_NEAR(pose_chi2 / pose_dim, 1.0, 0.35);
}

TEST(Factors, ImuFactorRejectsAnEmptyPreintegration) {
  imu::ImuPreintegrator pre{imu::PreintegrationConfig{}};
  EXPECT_THROW(odometry::ImuFactor{pre}, std::invalid_argument);
}

TEST(Information, DegenerateInputsLeaveDirectionsFree) {
  geometry::Matrix6d H = geometry::Matrix6d::Identity() * 100.0;
  H(3, 3) = 0.0;  // a tunnel: no information along body x
  H(3, 4) = H(4, 3) = -1e-13;  // round-off
  const Eigen::MatrixXd L = odometry::sqrt_information_from_information(H);
  EXPECT_LT(((L.transpose() * L) - H).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((L * Eigen::VectorXd::Unit(6, 3)).norm(), 1e-6);  // x translation is unconstrained

  geometry::Matrix6d C = geometry::Matrix6d::Identity() * 1e-4;
  C(3, 3) = 1e15;  // "I do not know x"
  const Eigen::MatrixXd Lc = odometry::sqrt_information_from_covariance(C);
  EXPECT_EQ((Lc * Eigen::VectorXd::Unit(6, 3)).norm(), 0.0);
  EXPECT_NEAR((Lc * Eigen::VectorXd::Unit(6, 0)).norm(), 100.0, 1e-9);

  geometry::Matrix6d bad = geometry::Matrix6d::Identity();
  bad(0, 1) = 0.5;  // not symmetric
  EXPECT_THROW(odometry::sqrt_information_from_information(bad), std::invalid_argument);
  bad = -geometry::Matrix6d::Identity();
  EXPECT_THROW(odometry::sqrt_information_from_covariance(bad), std::invalid_argument);
  bad = geometry::Matrix6d::Identity();
  bad(2, 2) = std::nan("");
  EXPECT_THROW(odometry::sqrt_information_from_covariance(bad), std::invalid_argument);
}

TEST(Factors, LidarMeasurementConvertsToTheBodyFrame) {
  // A measurement of world_T_lidar and its body-frame version give the same residual (to first
  // order) for body poses near the measurement.
  const test::SyntheticWindow w = test::make_synthetic_window({3});
  Eigen::Isometry3d body_T_lidar = Eigen::Isometry3d::Identity();
  body_T_lidar.linear() = geometry::so3_exp(Eigen::Vector3d(0.1, -0.2, 1.2)).toRotationMatrix();
  body_T_lidar.translation() = Eigen::Vector3d(0.3, -0.1, 0.4);
  sim::Rng rng(17);
  geometry::Matrix6d A;
  for (int i = 0; i < 36; ++i) A(i / 6, i % 6) = rng.normal();
  const geometry::Matrix6d information = A * A.transpose() * 1e3 + geometry::Matrix6d::Identity();
  const Eigen::Isometry3d world_T_lidar = test::pose_of(w.truth[1]) * body_T_lidar;
  const odometry::PoseMeasurement lidar = odometry::PoseMeasurement::from_information(world_T_lidar, information);
  const odometry::PoseFactor body{lidar.to_body(body_T_lidar)};
  EXPECT_LT((body.measurement.pose.matrix() - test::pose_of(w.truth[1]).matrix()).norm(), 1e-12);
  for (const auto& state : perturbed({w.truth[1]}, 8)) {
    // Small offsets (1e-4 scale) so that second-order terms are negligible.
    const Vector15d d = 1e-3 * odometry::local(w.truth[1], state);
    const imu::ImuState near = odometry::retract(w.truth[1], d);
    const Eigen::Isometry3d near_lidar = test::pose_of(near) * body_T_lidar;
    imu::ImuState as_lidar = near;
    as_lidar.R = near_lidar.linear();
    as_lidar.p = near_lidar.translation();
    const Eigen::VectorXd r_lidar = odometry::PoseFactor{lidar}.evaluate({&as_lidar}, nullptr);
    const Eigen::VectorXd r_body = body.evaluate({&near}, nullptr);
    EXPECT_LT((r_lidar - r_body).norm(), 1e-3 * r_lidar.norm()) << r_lidar.transpose() << "\n" << r_body.transpose();
    EXPECT_GT(r_lidar.norm(), 1e-3);
  }
}

TEST(Loss, WeightIsTheDerivativeOfRho) {
  for (const odometry::Loss loss : {odometry::Loss::trivial(), odometry::Loss::huber(2.0), odometry::Loss::cauchy(1.5)}) {
    for (double s : {0.1, 1.0, 3.9, 4.1, 25.0, 400.0}) {
      const double h = 1e-6 * s;
      EXPECT_NEAR(loss.weight(s), (loss.rho(s + h) - loss.rho(s - h)) / (2 * h), 1e-6) << s;
    }
  }
  EXPECT_LT(odometry::Loss::huber(1.0).rho(100.0), 100.0);  // outliers count less than squared
  odometry::FactorGraph g;
  g.add_state(0, imu::ImuState{});
  EXPECT_THROW(g.add("pose", {0}, odometry::PoseFactor{}, odometry::Loss::huber(0.0)), std::invalid_argument);
  EXPECT_THROW(g.add("pose", {0, 0}, odometry::RelativePoseFactor{}), std::invalid_argument);
  EXPECT_THROW(g.add("pose", {3}, odometry::PoseFactor{}), std::invalid_argument);
}

// A correction from the server moves the smoother's frame by a rotation about gravity and a
// translation: every factor, moved with the states, has the residual it had before.
TEST(Factors, AFrameMovedAboutGravityKeepsEveryResidual) {
  const test::SyntheticWindow w = test::make_synthetic_window();
  odometry::FactorGraph graph;
  const auto x = perturbed({w.truth[1], w.truth[2], w.truth[3]}, 6);
  for (std::uint64_t k = 0; k < 3; ++k) graph.add_state(k, x[k]);
  graph.add("state_prior", {0}, w.prior);
  graph.add("imu", {1, 2}, odometry::ImuFactor(w.imu[1]));
  graph.add("pose", {1}, odometry::PoseFactor{w.absolute[1]});
  graph.add("relative_pose", {1, 2}, odometry::RelativePoseFactor{w.relative[1]});
  graph.add("marginal_prior", {1, 2}, random_marginal_prior(w.truth[2], w.truth[3], 12, 11));
  std::vector<Eigen::VectorXd> before;
  for (const auto& f : graph.factors()) before.push_back(f.evaluate(graph.refs(f), nullptr));

  Eigen::Isometry3d shift = Eigen::Isometry3d::Identity();
  shift.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  shift.translation() = Eigen::Vector3d(3.0, -2.0, 0.5);
  graph.move_frame(shift);
  for (std::uint64_t k = 0; k < 3; ++k) {
    EXPECT_LT((graph.state(k).p - shift * x[k].p).norm(), 1e-12);
    EXPECT_LT((graph.state(k).v - shift.linear() * x[k].v).norm(), 1e-12);
  }
  for (std::size_t i = 0; i < graph.factors().size(); ++i) {
    const auto& f = graph.factors()[i];
    const Eigen::VectorXd r = f.evaluate(graph.refs(f), nullptr);
    EXPECT_LT((r - before[i]).norm(), 1e-9 * std::max(1.0, before[i].norm())) << f.type;
  }
  // A tilt would break the IMU factors' gravity: refused.
  Eigen::Isometry3d tilt = Eigen::Isometry3d::Identity();
  tilt.linear() = Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitX()).toRotationMatrix();
  EXPECT_THROW(graph.move_frame(tilt), std::invalid_argument);
}
