#include <gtest/gtest.h>

#include <random>

#include "colrio/backend/chordal_initialization.hpp"
#include "colrio/backend/g2o_graph.hpp"
#include "colrio/backend/gnc.hpp"
#include "colrio/backend/levenberg_marquardt.hpp"
#include "colrio/backend/pcm.hpp"

using namespace colrio;
using namespace colrio::backend;

namespace {

Eigen::Isometry3d pose(double x, double y, double z, double rx, double ry, double rz) {
  return geometry::make_pose(geometry::so3_exp(Eigen::Vector3d(rx, ry, rz)), Eigen::Vector3d(x, y, z));
}

// A helix of poses with odometry (known inliers), true loop closures between turns, and optionally
// gross outliers, with small noise on every measurement. Returns the true poses.
struct Helix {
  PoseGraph graph;
  std::vector<Eigen::Isometry3d> truth;
  std::vector<FactorId> loops, outliers;
};

Helix make_helix(int poses, int per_turn, int outliers, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.01);
  Helix h;
  for (int k = 0; k < poses; ++k) {
    const double a = 2.0 * M_PI * k / per_turn;
    h.truth.push_back(pose(5.0 * std::cos(a), 5.0 * std::sin(a), 0.2 * k, 0.0, 0.0, a + M_PI / 2));
  }
  auto noisy = [&](const Eigen::Isometry3d& T) {
    return T * pose(noise(rng), noise(rng), noise(rng), noise(rng), noise(rng), noise(rng));
  };
  const Matrix6d info = Matrix6d::Identity() * 1e4;
  // Odometry drifts: start from the composed noisy odometry.
  Eigen::Isometry3d odom = h.truth[0];
  h.graph.insert(0, odom);
  for (int k = 1; k < poses; ++k) {
    const Eigen::Isometry3d Z = noisy(h.truth[k - 1].inverse() * h.truth[k]);
    odom = odom * Z;
    h.graph.insert(k, odom);
    h.graph.add(BetweenFactor{Key(k - 1), Key(k), Z, info}, true);
  }
  for (int k = per_turn; k < poses; k += 2)
    h.loops.push_back(h.graph.add(BetweenFactor{Key(k - per_turn), Key(k), noisy(h.truth[k - per_turn].inverse() * h.truth[k]), info}));
  std::uniform_int_distribution<int> pick(0, poses - 1);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  while (int(h.outliers.size()) < outliers) {
    const int i = pick(rng), j = pick(rng);
    if (std::abs(i - j) < 2) continue;
    h.outliers.push_back(h.graph.add(BetweenFactor{Key(i), Key(j), pose(u(rng), u(rng), u(rng), u(rng), u(rng), u(rng)), info}));
  }
  return h;
}

double max_position_error(const Helix& h) {
  double worst = 0.0;
  for (std::size_t k = 0; k < h.truth.size(); ++k)
    worst = std::max(worst, (h.graph.pose(k).translation() - h.truth[k].translation()).norm());
  return worst;
}

}  // namespace

TEST(Optimization, IntelFromTheFileReachesTheReferenceChi2) {
  const io::G2oGraph g2o = io::read_g2o(std::string(COLRIO_SHARED_DATA) + "/pgo/intel.g2o");
  ASSERT_TRUE(g2o.planar);
  PoseGraph graph = to_pose_graph(g2o);
  chordal_initialization(graph);
  const OptimizationSummary s = optimize(graph);
  EXPECT_TRUE(s.converged) << s.message;
  // Reference (GTSAM, ../shared/data/README.md): 22.502630; within 0.1 %.
  EXPECT_NEAR(graph.chi2(), 22.502630, 22.502630 * 1e-3);
  EXPECT_NEAR(s.final_cost, graph.chi2(), 1e-9 * graph.chi2());  // Ceres' cost is our chi2
  // Planar in, planar out.
  for (const auto& [key, p] : graph.poses()) EXPECT_NEAR(p.translation().z(), 0.0, 1e-9);
}

TEST(Optimization, ChordalInitialisationRecoversAHelixFromDriftedOdometry) {
  Helix h = make_helix(120, 20, 0, 11);
  const double drifted = max_position_error(h);
  chordal_initialization(h.graph);
  EXPECT_LT(max_position_error(h), 0.5 * drifted);
  const double initialised = h.graph.chi2();
  optimize(h.graph);
  EXPECT_LT(h.graph.chi2(), initialised);
  EXPECT_LT(max_position_error(h), 0.3);  // the optimum, not the truth: 1 cm / 0.01 rad noise per edge
}

TEST(Optimization, TlsWeightIsBinaryOutsideTheTransitionBand) {
  const double c2 = 10.0, mu = 2.0;
  EXPECT_EQ(tls_weight(1.0, c2, mu), 1.0);
  EXPECT_EQ(tls_weight(100.0, c2, mu), 0.0);
  const double w = tls_weight(10.0, c2, mu);
  EXPECT_GT(w, 0.0);
  EXPECT_LT(w, 1.0);
}

TEST(Pcm, KeepsTheConsistentCliqueAndDropsTheRest) {
  Helix h = make_helix(80, 20, 6, 14);
  std::vector<Key> chain;
  for (Key k = 0; k < 80; ++k) chain.push_back(k);
  std::vector<FactorId> candidates = h.loops;
  candidates.insert(candidates.end(), h.outliers.begin(), h.outliers.end());
  PcmOptions options;
  const std::vector<FactorId> kept = pcm_consistent_set(h.graph, chain, candidates, options);
  for (const FactorId id : h.outliers) EXPECT_EQ(std::count(kept.begin(), kept.end(), id), 0) << "outlier kept";
  EXPECT_GE(kept.size(), h.loops.size() * 9 / 10);
  // The greedy clique finds the same set here.
  options.exact_max_size = 0;
  EXPECT_EQ(pcm_consistent_set(h.graph, chain, candidates, options).size(), kept.size());
}

TEST(Pcm, ExactMaximumCliqueOnAConstructedGraph) {
  // A 5-clique {0,1,2,3,4}, a 4-clique {5,6,7,8} and edges between them that form no larger clique.
  std::vector<std::vector<std::size_t>> adj(9);
  auto edge = [&](std::size_t a, std::size_t b) { adj[a].push_back(b); };
  for (std::size_t a = 0; a < 5; ++a)
    for (std::size_t b = a + 1; b < 5; ++b) edge(a, b);
  for (std::size_t a = 5; a < 9; ++a)
    for (std::size_t b = a + 1; b < 9; ++b) edge(a, b);
  edge(4, 5);
  edge(3, 5);
  edge(4, 6);
  const std::vector<std::size_t> clique = maximum_clique(adj, true);
  EXPECT_EQ(clique, (std::vector<std::size_t>{0, 1, 2, 3, 4}));
  EXPECT_EQ(maximum_clique(adj, false).size(), 5U);
  EXPECT_TRUE(maximum_clique({}, true).empty());
}
