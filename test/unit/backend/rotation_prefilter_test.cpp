#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "colrio/backend/chi_square.hpp"
#include "colrio/backend/chordal_initialization.hpp"
#include "colrio/backend/gnc.hpp"
#include "colrio/backend/levenberg_marquardt.hpp"
#include "rotation_prefilter/rotation_prefilter.hpp"

// The bench-only pre-filter of `colrio_bench pgo --rotation-prefilter` (test/bench/rotation_prefilter).
using namespace colrio;
using namespace colrio::backend;
using colrio::bench::noise_calibrated_barrier;
using colrio::bench::NoiseStatistic;
using colrio::bench::rotation_prefilter;
using colrio::bench::RotationPrefilterOptions;

namespace {

// Squared Mahalanobis distances of `n` residuals whose covariance is `scale` times the stated one.
std::vector<double> chi_square_samples(std::size_t n, int dof, double scale, unsigned seed) {
  std::mt19937 rng(seed);
  std::chi_squared_distribution<double> chi2(dof);
  std::vector<double> out(n);
  for (double& x : out) x = scale * chi2(rng);
  return out;
}

Eigen::Isometry3d pose(const Eigen::Vector3d& t, const Eigen::Vector3d& rotation_vector) {
  return geometry::make_pose(geometry::so3_exp(rotation_vector), t);
}

// A helix with true noise 1 cm, 0.01 rad and information stating sigma `stated_sigma` (m and rad),
// with odometry as known inliers, true loop closures between turns, and wrong loop closures with
// rotation wrong by 0.3 to 2 rad and translation by 4.5 to 6 m. With stated_sigma 1 the information
// overstates the noise a hundredfold, and the stated information cannot tell the wrong rotations
// from true ones (30 to 200 true sigmas, within the stated chi-square(3) barrier); at the true
// poses they fail the stated 6-dof barrier.
struct Helix {
  PoseGraph graph;
  std::vector<FactorId> loops, outliers;
};

Helix make_helix(int poses, int per_turn, int outliers, unsigned seed, double stated_sigma) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.01);
  std::vector<Eigen::Isometry3d> truth;
  for (int k = 0; k < poses; ++k) {
    const double a = 2.0 * M_PI * k / per_turn;
    truth.push_back(pose(Eigen::Vector3d(5.0 * std::cos(a), 5.0 * std::sin(a), 0.3 * k), Eigen::Vector3d(0, 0, a)));
  }
  auto noisy = [&](const Eigen::Isometry3d& T) {
    return T * pose(Eigen::Vector3d(noise(rng), noise(rng), noise(rng)), Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  };
  auto unit = [&]() {
    std::normal_distribution<double> n;
    return Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
  };
  Helix h;
  const Matrix6d info = Matrix6d::Identity() / (stated_sigma * stated_sigma);
  Eigen::Isometry3d odom = truth[0];
  h.graph.insert(0, odom);
  for (int k = 1; k < poses; ++k) {
    const Eigen::Isometry3d Z = noisy(truth[k - 1].inverse() * truth[k]);
    odom = odom * Z;
    h.graph.insert(k, odom);
    h.graph.add(BetweenFactor{Key(k - 1), Key(k), Z, info}, true);
  }
  for (int k = per_turn; k < poses; k += 2)
    h.loops.push_back(h.graph.add(BetweenFactor{Key(k - per_turn), Key(k), noisy(truth[k - per_turn].inverse() * truth[k]), info}));
  std::uniform_int_distribution<int> pick(0, poses - 1);
  std::uniform_real_distribution<double> angle(0.3, 2.0), offset(4.5, 6.0);
  while (int(h.outliers.size()) < outliers) {
    const int i = pick(rng), j = pick(rng);
    if (std::abs(i - j) < 2) continue;
    const Eigen::Isometry3d wrong = pose(offset(rng) * unit(), angle(rng) * unit());
    h.outliers.push_back(h.graph.add(BetweenFactor{Key(i), Key(j), truth[i].inverse() * truth[j] * wrong, info}));
  }
  return h;
}

}  // namespace

TEST(RotationPrefilter, BarrierFollowsTheScaleOfTheKnownResiduals) {
  const double p = 0.99, c2 = chi_square_quantile(p, 6);
  const std::size_t tested = 3000;
  const double joint = chi_square_quantile(1.0 - (1.0 - p) / tested, 6);
  for (const double scale : {1e-4, 1e-2}) {
    const std::vector<double> known = chi_square_samples(2000, 6, scale, 1);
    for (const NoiseStatistic statistic : {NoiseStatistic::median, NoiseStatistic::largest}) {
      double s = 0.0;
      const double barrier = noise_calibrated_barrier(known, tested, 6, p, c2, statistic, &s);
      // The estimate is that of the law the samples came from; the largest of 2000 is noisier.
      EXPECT_NEAR(s / scale, 1.0, statistic == NoiseStatistic::median ? 0.1 : 0.35);
      EXPECT_DOUBLE_EQ(barrier, s * joint);
      // Residuals from the same law pass (all of them with about probability p at the true scale;
      // the estimated scale is a little off, so count).
      const std::vector<double> fresh = chi_square_samples(tested, 6, scale, 2);
      const auto failed = std::count_if(fresh.begin(), fresh.end(), [&](double r2) { return r2 >= barrier; });
      EXPECT_LE(failed, 2);
      EXPECT_LT(barrier, chi_square_quantile(0.5, 6) * scale * 20.0);  // far below c2 for these scales
    }
  }
}

TEST(RotationPrefilter, CalibratedOrUncertainNoiseKeepsTheStatedBarrier) {
  const double p = 0.99, c2 = chi_square_quantile(p, 6);
  double s = 0.0;
  // Residuals as the information says: the joint barrier is above c2, which is kept.
  EXPECT_EQ(noise_calibrated_barrier(chi_square_samples(2000, 6, 1.0, 3), 3000, 6, p, c2, NoiseStatistic::largest, &s), c2);
  EXPECT_NEAR(s, 1.0, 0.35);
  // Noisier than stated: never loosened.
  EXPECT_EQ(noise_calibrated_barrier(chi_square_samples(2000, 6, 50.0, 4), 3000, 6, p, c2, NoiseStatistic::median), c2);
  // Too few known inliers to see the tail at p, or nothing to test: unchanged, s reported as 1.
  EXPECT_EQ(noise_calibrated_barrier(chi_square_samples(50, 6, 1e-4, 5), 3000, 6, p, c2, NoiseStatistic::median, &s), c2);
  EXPECT_EQ(s, 1.0);
  EXPECT_EQ(noise_calibrated_barrier(chi_square_samples(2000, 6, 1e-4, 6), 0, 6, p, c2, NoiseStatistic::median), c2);
}

// The graph without its outliers, solved: the reference.
static PoseGraph inliers_optimum(const Helix& h) {
  PoseGraph clean = h.graph;
  for (const FactorId id : h.outliers) clean.remove(id);
  chordal_initialization(clean);
  optimize(clean);
  return clean;
}

// The pre-filter, then chordal initialisation over what it kept and GNC-TLS warm started from those
// weights (a wrongly rejected loop closure can come back on its full residual).
static GncSummary prefiltered_gnc(PoseGraph& graph, const RotationPrefilterOptions& options, double* noise_scale = nullptr) {
  const double s = rotation_prefilter(graph, options).noise_scale;
  if (noise_scale) *noise_scale = s;
  chordal_initialization(graph);
  GncOptions warm;
  warm.warm_start = true;
  return gnc_tls(graph, warm);
}

TEST(RotationPrefilter, FlagsRandomRotationsUnderCalibratedNoise) {
  Helix h = make_helix(120, 20, 12, 15, 0.01);
  RotationPrefilterOptions uncalibrated;
  uncalibrated.calibrate_noise_scale = false;
  EXPECT_EQ(rotation_prefilter(h.graph, uncalibrated).rejected, h.outliers.size());
  for (const FactorId id : h.outliers) EXPECT_EQ(h.graph.weight(id), 0.0);
  for (const FactorId id : h.loops) EXPECT_EQ(h.graph.weight(id), 1.0);
}

TEST(RotationPrefilter, ThenGncFindsEveryOutlierFromTheDriftedOdometry) {
  Helix h = make_helix(200, 20, 20, 13, 0.01);
  const PoseGraph clean = inliers_optimum(h);

  // The information states the noise: no calibration needed (calibrated on the odometry, which
  // fits its own edges more closely than the loops that absorb its drift, the barrier drops below
  // 17 of the 90 true loops here).
  RotationPrefilterOptions options;
  options.calibrate_noise_scale = false;
  const GncSummary s = prefiltered_gnc(h.graph, options);
  EXPECT_EQ(s.outliers.size(), h.outliers.size());
  for (const FactorId id : h.outliers) EXPECT_EQ(h.graph.weight(id), 0.0) << "outlier " << id << " kept";
  for (const FactorId id : h.loops) EXPECT_EQ(h.graph.weight(id), 1.0) << "inlier " << id << " rejected";
  for (const auto& [key, p] : clean.poses()) EXPECT_LT((h.graph.pose(key).translation() - p.translation()).norm(), 1e-6);
}

TEST(RotationPrefilter, RejectsOutliersTheOverstatedNoiseHides) {
  Helix h = make_helix(300, 20, 30, 21, 1.0);
  const PoseGraph clean = inliers_optimum(h);

  // The stated information does not reject them on rotations (uncalibrated) ...
  RotationPrefilterOptions uncalibrated;
  uncalibrated.calibrate_noise_scale = false;
  PoseGraph stated = h.graph;
  rotation_prefilter(stated, uncalibrated);
  std::size_t kept_on_rotation = 0;
  for (const FactorId id : h.outliers) kept_on_rotation += stated.weight(id) > 0.0;
  EXPECT_GT(kept_on_rotation, h.outliers.size() / 2);
  PoseGraph trusting = h.graph;
  prefiltered_gnc(trusting, uncalibrated);
  std::size_t kept_uncalibrated = 0;
  for (const FactorId id : h.outliers) kept_uncalibrated += trusting.weight(id) > 0.0;
  EXPECT_GT(kept_uncalibrated, h.outliers.size() / 2);  // ... nor does GNC over the full residuals trusting it

  double noise_scale = 1.0;
  prefiltered_gnc(h.graph, RotationPrefilterOptions{}, &noise_scale);
  EXPECT_LT(noise_scale, 1e-2);  // the true noise is a hundredth of the stated one
  for (const FactorId id : h.outliers) EXPECT_EQ(h.graph.weight(id), 0.0) << "outlier " << id << " kept";
  for (const FactorId id : h.loops) EXPECT_EQ(h.graph.weight(id), 1.0) << "inlier " << id << " rejected";
  for (const auto& [key, p] : clean.poses()) EXPECT_LT((h.graph.pose(key).translation() - p.translation()).norm(), 1e-6);
}
