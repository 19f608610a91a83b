#include "colrio/backend/gnc.hpp"

#include <algorithm>
#include <cmath>

#include "colrio/backend/chi_square.hpp"
#include "colrio/backend/coarse_graph.hpp"

namespace colrio::backend {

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

}  // namespace colrio::backend
