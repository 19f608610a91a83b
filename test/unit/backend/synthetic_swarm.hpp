#pragma once
// A synthetic swarm graph for the back-end's solver tests and `colrio_bench backend`: robots
// roaming one square at a keyframe per metre, with noisy odometry, intra- and inter-robot loop
// closures where their true paths come close (a fraction of the inter-robot ones false, as
// perceptual aliasing makes them), and UWB ranges between robots in range with a bias per pair
// and a few non-line-of-sight ones. The graph arrives step by step as a server receives it: at
// step k every robot's keyframe k with its odometry factor, then that step's loops and ranges.
//
// Keys: robot << 32 | keyframe. Every robot has a prior on its first pose at its true start with
// an alignment error (exact and strong for robot 0, the gauge; for the others weak, at
// start_sigma from the truth, as an alignment leaves it): the graph is a swarm already in one
// frame, as the server solves it after the robots have joined, not the joining itself.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include <Eigen/Geometry>

#include "colrio/backend/pose_graph.hpp"
#include "colrio/geometry/so3.hpp"

namespace colrio::backend::testing {

struct SyntheticSwarmOptions {
  int robots = 10;
  int keyframes = 500;       ///< per robot, one per metre
  double area_m = 80.0;      ///< side of the square the robots roam
  /// Per keyframe step: a heading random walk of 0.3 mrad per metre drifts about 0.4 % over 500 m,
  /// as the odometry measured on the simulated scenarios (0.1 to 0.5 %).
  double odometry_sigma_m = 0.005, odometry_sigma_rad = 0.0003;
  /// Error of each robot's start in the common frame, as a loop-set or range alignment leaves it.
  double start_sigma_m = 0.05, start_sigma_rad = 0.005;
  double loop_radius_m = 3.0;       ///< true distance within which a place is recognised
  double loop_probability = 0.2;    ///< chance per keyframe that a revisit is detected
  int loop_exclude_recent = 30;     ///< same-robot keyframes too recent to be a loop
  double loop_sigma_m = 0.01, loop_sigma_rad = 0.001;
  double false_loop_fraction = 0.05;  ///< of the inter-robot loops
  double range_max_m = 30.0;
  double range_probability = 0.3;  ///< per pair in range and keyframe step
  double range_sigma_m = 0.1, range_bias_m = 0.1, range_stated_sigma_m = 0.15;
  double nlos_fraction = 0.03;     ///< ranges with a positive bias of 0.3 to 2 m
  std::uint64_t seed = 1;
};

inline Key swarm_key(int robot, int keyframe) {
  return (static_cast<Key>(robot) << 32) | static_cast<std::uint32_t>(keyframe);
}

struct SyntheticFactor {
  Factor factor;
  bool known_inlier = false;
  bool outlier = false;  ///< false loop or non-line-of-sight range
};

struct SyntheticStep {
  std::vector<std::pair<Key, Eigen::Isometry3d>> first_poses;  ///< robots starting now, initial estimate
  std::vector<BetweenFactor> odometry;  ///< a new keyframe's pose is its predecessor's composed with it
  std::vector<SyntheticFactor> factors;  ///< priors, loops and ranges
};

struct SyntheticSwarm {
  std::vector<std::vector<Eigen::Isometry3d>> truth;  ///< [robot][keyframe] world_T_body
  std::vector<SyntheticStep> steps;
  std::size_t loops = 0, false_loops = 0, ranges = 0, nlos_ranges = 0;
};

inline SyntheticSwarm make_synthetic_swarm(const SyntheticSwarmOptions& o) {
  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  auto noise = [&](double sigma) -> Eigen::Vector3d {  // draws in a fixed order
    Eigen::Vector3d v;
    for (int i = 0; i < 3; ++i) v[i] = sigma * normal(rng);
    return v;
  };
  auto diagonal = [](double sigma_rad, double sigma_m) {
    Matrix6d info = Matrix6d::Zero();
    info.diagonal() << Eigen::Vector3d::Constant(1.0 / (sigma_rad * sigma_rad)),
        Eigen::Vector3d::Constant(1.0 / (sigma_m * sigma_m));
    return info;
  };
  auto perturb = [&](const Eigen::Isometry3d& T, double sigma_rad, double sigma_m) {
    Vector6d d;
    d.head<3>() = noise(sigma_rad);
    d.tail<3>() = noise(sigma_m);
    return retract(T, d);
  };

  SyntheticSwarm s;
  const double half = 0.5 * o.area_m;
  // Paths: a heading random walk at 1 m per keyframe, turned back towards the centre near the
  // border, with a gentle height profile (roll and pitch stay small).
  for (int r = 0; r < o.robots; ++r) {
    std::vector<Eigen::Isometry3d> path;
    Eigen::Vector2d p(half * (2.0 * uniform(rng) - 1.0), half * (2.0 * uniform(rng) - 1.0));
    double heading = 2.0 * M_PI * uniform(rng);
    for (int k = 0; k < o.keyframes; ++k) {
      if (std::max(std::abs(p.x()), std::abs(p.y())) > 0.85 * half) {
        const double to_centre = std::atan2(-p.y(), -p.x());
        heading += 0.3 * std::remainder(to_centre - heading, 2.0 * M_PI);
      } else {
        heading += 0.15 * normal(rng);
      }
      p += Eigen::Vector2d(std::cos(heading), std::sin(heading));
      const double z = 0.5 * std::sin(0.05 * p.x()) * std::cos(0.04 * p.y());
      Eigen::Isometry3d T = geometry::make_pose(
          Eigen::Quaterniond(Eigen::AngleAxisd(heading, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(0.02 * std::sin(0.1 * k), Eigen::Vector3d::UnitX())),
          Eigen::Vector3d(p.x(), p.y(), z));
      path.push_back(T);
    }
    s.truth.push_back(std::move(path));
  }

  std::vector<double> pair_bias(static_cast<std::size_t>(o.robots * o.robots));
  for (double& b : pair_bias) b = o.range_bias_m * (2.0 * uniform(rng) - 1.0);
  const Matrix6d odometry_info = diagonal(o.odometry_sigma_rad, o.odometry_sigma_m);
  const Matrix6d loop_info = diagonal(o.loop_sigma_rad, o.loop_sigma_m);
  const double range_variance = o.range_stated_sigma_m * o.range_stated_sigma_m;
  auto position = [&](int r, int k) { return s.truth[r][k].translation(); };

  for (int k = 0; k < o.keyframes; ++k) {
    SyntheticStep step;
    for (int r = 0; r < o.robots; ++r) {
      if (k == 0) {
        const bool gauge = r == 0;
        const Eigen::Isometry3d start =
            gauge ? s.truth[r][0] : perturb(s.truth[r][0], o.start_sigma_rad, o.start_sigma_m);
        step.first_poses.push_back({swarm_key(r, 0), start});
        PriorFactor prior{swarm_key(r, 0), start,
                          gauge ? diagonal(1e-4, 1e-3) : diagonal(10.0 * o.start_sigma_rad, 10.0 * o.start_sigma_m)};
        step.factors.push_back({prior, /*known_inlier=*/true, false});
        continue;
      }
      const Eigen::Isometry3d measured =
          perturb(s.truth[r][k - 1].inverse() * s.truth[r][k], o.odometry_sigma_rad, o.odometry_sigma_m);
      step.odometry.push_back({swarm_key(r, k - 1), swarm_key(r, k), measured, odometry_info});
    }
    // Loops: robot r's keyframe k against the nearest earlier keyframe within the radius.
    for (int r = 0; r < o.robots; ++r) {
      if (uniform(rng) >= o.loop_probability) continue;
      int best_robot = -1, best_k = -1;
      double best = o.loop_radius_m;
      for (int q = 0; q < o.robots; ++q)
        for (int j = 0; j <= (q == r ? k - o.loop_exclude_recent : k); ++j) {
          const double d = (position(q, j) - position(r, k)).norm();
          if (d < best) best = d, best_robot = q, best_k = j;
        }
      if (best_robot < 0) continue;
      const bool inter = best_robot != r;
      SyntheticFactor f;
      f.known_inlier = !inter;  // intra-robot loops pass the server's odometry check first
      BetweenFactor loop{swarm_key(best_robot, best_k), swarm_key(r, k), Eigen::Isometry3d::Identity(), loop_info};
      if (inter && uniform(rng) < o.false_loop_fraction) {
        // Aliasing: a keyframe of another robot somewhere else, a plausible small offset.
        const int q = (r + 1 + static_cast<int>(uniform(rng) * (o.robots - 1))) % o.robots;
        loop.from = swarm_key(q, static_cast<int>(uniform(rng) * (k + 1)));
        loop.measured = geometry::make_pose(
            Eigen::Quaterniond(Eigen::AngleAxisd(0.5 * (2.0 * uniform(rng) - 1.0), Eigen::Vector3d::UnitZ())),
            Eigen::Vector3d(3.0 * (2.0 * uniform(rng) - 1.0), 3.0 * (2.0 * uniform(rng) - 1.0), 0.0));
        f.outlier = true;
        ++s.false_loops;
      } else {
        loop.measured = perturb(s.truth[best_robot][best_k].inverse() * s.truth[r][k], o.loop_sigma_rad, o.loop_sigma_m);
      }
      f.factor = loop;
      step.factors.push_back(f);
      ++s.loops;
    }
    // Ranges between the robots' keyframes k (antennas at the body origins).
    for (int a = 0; a < o.robots; ++a)
      for (int b = a + 1; b < o.robots; ++b) {
        const double d = (position(a, k) - position(b, k)).norm();
        if (d > o.range_max_m || uniform(rng) >= o.range_probability) continue;
        SyntheticFactor f;
        RangeFactor range;
        range.from = swarm_key(a, k);
        range.to = swarm_key(b, k);
        range.range = d + pair_bias[static_cast<std::size_t>(a * o.robots + b)] + o.range_sigma_m * normal(rng);
        if (uniform(rng) < o.nlos_fraction) {
          range.range += 0.3 + 1.7 * uniform(rng);
          f.outlier = true;
          ++s.nlos_ranges;
        }
        range.variance = range_variance;
        f.factor = range;
        step.factors.push_back(f);
        ++s.ranges;
      }
    s.steps.push_back(std::move(step));
  }
  return s;
}

/// Adds one step to `graph`: new poses (a robot's first from the step, the others composed from
/// their predecessor's current estimate), then its factors. Returns the ids of the outliers added.
inline std::vector<FactorId> apply_step(const SyntheticStep& step, PoseGraph& graph) {
  for (const auto& [key, pose] : step.first_poses) graph.insert(key, pose);
  for (const BetweenFactor& odo : step.odometry) {
    graph.insert(odo.to, graph.pose(odo.from) * odo.measured);
    graph.add(odo, /*known_inlier=*/true);
  }
  std::vector<FactorId> outliers;
  for (const SyntheticFactor& f : step.factors) {
    const FactorId id = graph.add(f.factor, f.known_inlier);
    if (f.outlier) outliers.push_back(id);
  }
  return outliers;
}

/// RMS position error against the truth over the swarm's keyframes in `graph`.
inline double position_rmse(const PoseGraph& graph, const SyntheticSwarm& swarm) {
  double sse = 0.0;
  std::size_t n = 0;
  for (std::size_t r = 0; r < swarm.truth.size(); ++r)
    for (std::size_t k = 0; k < swarm.truth[r].size(); ++k) {
      const Key key = swarm_key(static_cast<int>(r), static_cast<int>(k));
      if (!graph.contains(key)) continue;
      sse += (graph.pose(key).translation() - swarm.truth[r][k].translation()).squaredNorm();
      ++n;
    }
  return n > 0 ? std::sqrt(sse / static_cast<double>(n)) : 0.0;
}

}  // namespace colrio::backend::testing
