#include "colrio/backend/gnc.hpp"

#include <algorithm>
#include <cmath>

#include "colrio/backend/chi_square.hpp"
#include "colrio/backend/chordal_initialization.hpp"
#include "colrio/backend/coarse_graph.hpp"

namespace colrio::backend {

double noise_calibrated_barrier(const std::vector<double>& known_r2, std::size_t tested, int dof,
                                double inlier_probability, double uncalibrated, NoiseStatistic statistic,
                                double* scale) {
  if (scale) *scale = 1.0;
  const std::size_t n = known_r2.size();
  if (tested == 0 || double(n) * (1.0 - inlier_probability) < 1.0) return uncalibrated;
  std::vector<double> r2 = known_r2;
  double s;
  if (statistic == NoiseStatistic::median) {
    std::nth_element(r2.begin(), r2.begin() + n / 2, r2.end());
    s = r2[n / 2] / chi_square_quantile(0.5, dof);
  } else {
    s = *std::max_element(r2.begin(), r2.end()) / chi_square_quantile(double(n) / (n + 1.0), dof);
  }
  if (scale) *scale = s;
  const double joint = chi_square_quantile(1.0 - (1.0 - inlier_probability) / double(tested), dof);
  return std::min(uncalibrated, s * joint);
}

double tls_weight(double r2, double c2, double mu) {
  if (r2 >= (mu + 1.0) / mu * c2) return 0.0;
  if (r2 <= mu / (mu + 1.0) * c2) return 1.0;
  return std::clamp(std::sqrt(c2 / r2) * std::sqrt(mu * (mu + 1.0)) - mu, 0.0, 1.0);
}

namespace {

// A factor GNC re-weights, with its chi-square barrier.
struct Graduated {
  FactorId id;
  double c2;
};

std::vector<Graduated> graduated_factors(const PoseGraph& graph, double inlier_probability) {
  const double c2_pose = chi_square_quantile(inlier_probability, 6);
  const double c2_range = chi_square_quantile(inlier_probability, 1);
  std::vector<Graduated> out;
  for (const auto& [id, entry] : graph.factors())
    if (!entry.known_inlier) out.push_back({id, factor_dimension(entry.factor) == 1 ? c2_range : c2_pose});
  return out;
}

// TLS's binary weights, w = [r2 < c2], at the current estimate; true if one changed.
bool set_tls_weights(PoseGraph& graph, const std::vector<Graduated>& graduated) {
  bool changed = false;
  for (const Graduated& g : graduated) {
    const double w = graph.squared_mahalanobis(g.id) < g.c2 ? 1.0 : 0.0;
    changed = changed || w != graph.weight(g.id);
    graph.set_weight(g.id, w);
  }
  return changed;
}

}  // namespace

GncSummary gnc_tls(PoseGraph& graph, const GncOptions& options) {
  GncSummary summary;
  const std::vector<Graduated> graduated = graduated_factors(graph, options.inlier_probability);
  for (const auto& [id, entry] : graph.factors())
    if (entry.known_inlier || !options.warm_start) graph.set_weight(id, 1.0);

  LevenbergMarquardt lm(graph, options.lm);
  // The convex start: least squares over everything (or over the warm start's weights).
  summary.lm_iterations += lm.optimize().iterations;

  if (!graduated.empty()) {
    // mu0 so that the largest residual sits just inside the non-convex region (paper, eq. 14).
    double max_ratio = 0.0;
    for (const Graduated& g : graduated)
      if (graph.weight(g.id) > 0.0) max_ratio = std::max(max_ratio, graph.squared_mahalanobis(g.id) / g.c2);
    double mu = 1.0 / (2.0 * max_ratio - 1.0);
    if (max_ratio > 1.0) {
      LevenbergMarquardtOptions inner = options.lm;
      inner.max_iterations = options.inner_iterations;
      lm.options() = inner;
      for (int outer = 0; outer < options.max_outer_iterations; ++outer) {
        ++summary.outer_iterations;
        double change = 0.0;
        bool binary = true;
        for (const Graduated& g : graduated) {
          const double w = tls_weight(graph.squared_mahalanobis(g.id), g.c2, mu);
          change += std::abs(w - graph.weight(g.id));
          binary = binary && (w == 0.0 || w == 1.0);
          graph.set_weight(g.id, w);
        }
        if (binary && change == 0.0 && outer > 0) break;
        summary.lm_iterations += lm.optimize().iterations;
        mu *= options.mu_step;
      }
    }
    // GNC ends at TLS (mu -> infinity), whose weights are binary: w = [r2 < c2]. Continue that
    // alternation to a fixed point, with full solves, so that factors rejected while the estimate
    // was still poor are re-admitted once the accepted ones have pulled it into place.
    lm.options() = options.lm;
    for (int round = 0; round <= options.max_tls_rounds; ++round) {
      const bool changed = set_tls_weights(graph, graduated);
      if (!changed && round > 0) break;  // a fixed point, after at least one full solve
      if (changed) ++summary.tls_rounds;
      summary.lm_iterations += lm.optimize().iterations;
    }
    for (const Graduated& g : graduated)
      if (graph.weight(g.id) == 0.0) summary.outliers.push_back(g.id);
  }
  if (graduated.empty()) summary.lm_iterations += lm.optimize().iterations;
  summary.final_cost = graph.weighted_chi2();
  return summary;
}

GncSummary gnc_tls_coarse(PoseGraph& graph, const GncOptions& options, int stride) {
  CoarseGraph coarse = coarsen(graph, stride);
  GncSummary summary = gnc_tls(coarse.graph, options);
  expand(coarse, graph);
  const std::vector<Graduated> graduated = graduated_factors(graph, options.inlier_probability);
  // The expanded coarse solution is inside the whole graph's quadratic basin: one Gauss-Newton
  // step (one factorisation of the whole graph) per TLS round. On 10 robots x 500 keyframes a
  // second step lowered the chi2 by 4e-7 of itself and left the rmse unchanged.
  LevenbergMarquardtOptions final_options = options.lm;
  final_options.max_iterations = 1;
  LevenbergMarquardt lm(graph, final_options);
  summary.lm_iterations += lm.optimize().iterations;
  summary.tls_rounds = 0;
  for (int round = 0; round < options.max_tls_rounds && set_tls_weights(graph, graduated); ++round) {
    ++summary.tls_rounds;
    summary.lm_iterations += lm.optimize().iterations;
  }
  summary.outliers.clear();
  for (const Graduated& g : graduated)
    if (graph.weight(g.id) == 0.0) summary.outliers.push_back(g.id);
  summary.final_cost = graph.weighted_chi2();
  return summary;
}

std::size_t gnc_tls_rotations(PoseGraph& graph, const GncOptions& options, double* noise_scale) {
  if (noise_scale) *noise_scale = 1.0;
  const double c2 = chi_square_quantile(options.inlier_probability, 3);
  std::vector<std::pair<FactorId, const BetweenFactor*>> graduated, known;
  for (const auto& [id, entry] : graph.factors()) {
    graph.set_weight(id, 1.0);
    if (const auto* b = std::get_if<BetweenFactor>(&entry.factor)) (entry.known_inlier ? known : graduated).push_back({id, b});
  }
  if (graduated.empty()) return 0;
  std::vector<double> r2(graduated.size()), known_r2(known.size());
  ChordalRotations rotations(graph);
  auto rotation_r2 = [](const BetweenFactor& f, const std::map<Key, Eigen::Matrix3d>& R) {
    const Eigen::Vector3d e = geometry::so3_log(
        Eigen::Matrix3d(f.measured.linear().transpose() * R.at(f.from).transpose() * R.at(f.to)));
    return e.dot(f.information.topLeftCorner<3, 3>() * e);
  };
  auto residuals = [&]() {
    const std::map<Key, Eigen::Matrix3d> R = rotations.solve(graph);
    double max_r2 = 0.0;
    for (std::size_t k = 0; k < graduated.size(); ++k) {
      r2[k] = rotation_r2(*graduated[k].second, R);
      max_r2 = std::max(max_r2, r2[k]);
    }
    for (std::size_t k = 0; k < known.size(); ++k) known_r2[k] = rotation_r2(*known[k].second, R);
    return max_r2;
  };
  const double max_r2 = residuals();
  if (max_r2 > c2) {
    double mu = c2 / (2.0 * max_r2 - c2);
    for (int outer = 0; outer < options.max_outer_iterations; ++outer) {
      bool binary = true;
      double change = 0.0;
      for (std::size_t k = 0; k < graduated.size(); ++k) {
        const double w = tls_weight(r2[k], c2, mu);
        binary = binary && (w == 0.0 || w == 1.0);
        change += std::abs(w - graph.weight(graduated[k].first));
        graph.set_weight(graduated[k].first, w);
      }
      if (binary && change == 0.0 && outer > 0) break;
      residuals();
      mu *= options.mu_step;
    }
  }
  // TLS's binary weights; with calibration, rounds to a fixed point of the barrier calibrated on
  // the known inliers' rotation residuals (each round one linear solve).
  if (!options.calibrate_noise_scale) {
    for (std::size_t k = 0; k < graduated.size(); ++k) graph.set_weight(graduated[k].first, r2[k] < c2 ? 1.0 : 0.0);
  } else {
    for (const NoiseStatistic statistic : {NoiseStatistic::median, NoiseStatistic::largest}) {
      for (int round = 0; round <= options.max_tls_rounds; ++round) {
        // While the median cleans a bent estimate, each factor gets the ordinary test at
        // inlier_probability (tested = 1), which contracts; the final barrier from the largest
        // residual is joint over every tested factor, which re-admits the tail of true ones.
        const std::size_t tested = statistic == NoiseStatistic::median ? 1 : graduated.size();
        const double barrier =
            noise_calibrated_barrier(known_r2, tested, 3, options.inlier_probability, c2, statistic, noise_scale);
        bool changed = false;
        for (std::size_t k = 0; k < graduated.size(); ++k) {
          const double w = r2[k] < barrier ? 1.0 : 0.0;
          changed = changed || w != graph.weight(graduated[k].first);
          graph.set_weight(graduated[k].first, w);
        }
        if (!changed) break;
        residuals();
      }
    }
  }
  std::size_t rejected = 0;
  for (std::size_t k = 0; k < graduated.size(); ++k) rejected += graph.weight(graduated[k].first) == 0.0 ? 1 : 0;
  return rejected;
}

GncSummary robust_optimize(PoseGraph& graph, const GncOptions& options) {
  double noise_scale = 1.0;
  gnc_tls_rotations(graph, options, &noise_scale);
  chordal_initialization(graph);
  GncOptions warm = options;
  warm.warm_start = true;
  GncSummary summary = gnc_tls(graph, warm);
  summary.noise_scale = noise_scale;
  return summary;
}

}  // namespace colrio::backend
