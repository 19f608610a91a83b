#include "rotation_prefilter/rotation_prefilter.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

#include "colrio/backend/chi_square.hpp"
#include "colrio/backend/chordal_initialization.hpp"
#include "colrio/backend/gnc.hpp"
#include "colrio/geometry/so3.hpp"

namespace colrio::bench {

using backend::BetweenFactor;
using backend::chi_square_quantile;
using backend::FactorId;
using backend::Key;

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

namespace {

// The rotation residuals of the graduated and the known between factors at the chordal rotations
// of the currently weighted graph.
class RotationResiduals {
 public:
  explicit RotationResiduals(backend::PoseGraph& graph) : graph_(graph), rotations_(graph) {
    for (const auto& [id, entry] : graph.factors()) {
      graph.set_weight(id, 1.0);
      if (const auto* b = std::get_if<BetweenFactor>(&entry.factor))
        (entry.known_inlier ? known_ : graduated_).push_back({id, b});
    }
    r2.resize(graduated_.size());
    known_r2.resize(known_.size());
  }

  std::size_t size() const { return graduated_.size(); }
  FactorId id(std::size_t k) const { return graduated_[k].first; }

  // Re-solves the rotations with the graph's weights; returns the largest graduated residual.
  double update() {
    const std::map<Key, Eigen::Matrix3d> R = rotations_.solve(graph_);
    double max_r2 = 0.0;
    for (std::size_t k = 0; k < graduated_.size(); ++k) {
      r2[k] = residual(*graduated_[k].second, R);
      max_r2 = std::max(max_r2, r2[k]);
    }
    for (std::size_t k = 0; k < known_.size(); ++k) known_r2[k] = residual(*known_[k].second, R);
    return max_r2;
  }

  std::vector<double> r2, known_r2;

 private:
  static double residual(const BetweenFactor& f, const std::map<Key, Eigen::Matrix3d>& R) {
    const Eigen::Vector3d e = geometry::so3_log(
        Eigen::Matrix3d(f.measured.linear().transpose() * R.at(f.from).transpose() * R.at(f.to)));
    return e.dot(f.information.topLeftCorner<3, 3>() * e);
  }

  backend::PoseGraph& graph_;
  backend::ChordalRotations rotations_;
  std::vector<std::pair<FactorId, const BetweenFactor*>> graduated_, known_;
};

// GNC-TLS from the least-squares rotations to binary weights.
void graduate(backend::PoseGraph& graph, RotationResiduals& residuals, double c2, const RotationPrefilterOptions& options) {
  const double max_r2 = residuals.update();
  if (max_r2 <= c2) return;
  double mu = c2 / (2.0 * max_r2 - c2);
  for (int outer = 0; outer < options.max_outer_iterations; ++outer) {
    bool binary = true;
    double change = 0.0;
    for (std::size_t k = 0; k < residuals.size(); ++k) {
      const double w = backend::tls_weight(residuals.r2[k], c2, mu);
      binary = binary && (w == 0.0 || w == 1.0);
      change += std::abs(w - graph.weight(residuals.id(k)));
      graph.set_weight(residuals.id(k), w);
    }
    if (binary && change == 0.0 && outer > 0) return;
    residuals.update();
    mu *= options.mu_step;
  }
}

// Binary rounds to a fixed point of the barrier calibrated on the known inliers' residuals.
void calibrated_rounds(backend::PoseGraph& graph, RotationResiduals& residuals, double c2,
                       const RotationPrefilterOptions& options, double* noise_scale) {
  for (const NoiseStatistic statistic : {NoiseStatistic::median, NoiseStatistic::largest}) {
    for (int round = 0; round <= options.max_rounds; ++round) {
      // While the median cleans a bent estimate, each factor gets the ordinary test at
      // inlier_probability (tested = 1), which contracts; the final barrier from the largest
      // residual is joint over every tested factor, which re-admits the tail of true ones.
      const std::size_t tested = statistic == NoiseStatistic::median ? 1 : residuals.size();
      const double barrier = noise_calibrated_barrier(residuals.known_r2, tested, 3, options.inlier_probability, c2,
                                                      statistic, noise_scale);
      bool changed = false;
      for (std::size_t k = 0; k < residuals.size(); ++k) {
        const double w = residuals.r2[k] < barrier ? 1.0 : 0.0;
        changed = changed || w != graph.weight(residuals.id(k));
        graph.set_weight(residuals.id(k), w);
      }
      if (!changed) break;
      residuals.update();
    }
  }
}

}  // namespace

RotationPrefilterResult rotation_prefilter(backend::PoseGraph& graph, const RotationPrefilterOptions& options) {
  RotationPrefilterResult result;
  const double c2 = chi_square_quantile(options.inlier_probability, 3);
  RotationResiduals residuals(graph);
  if (residuals.size() == 0) return result;
  graduate(graph, residuals, c2, options);
  if (options.calibrate_noise_scale) {
    calibrated_rounds(graph, residuals, c2, options, &result.noise_scale);
  } else {
    for (std::size_t k = 0; k < residuals.size(); ++k)
      graph.set_weight(residuals.id(k), residuals.r2[k] < c2 ? 1.0 : 0.0);
  }
  for (std::size_t k = 0; k < residuals.size(); ++k) result.rejected += graph.weight(residuals.id(k)) == 0.0 ? 1 : 0;
  return result;
}

}  // namespace colrio::bench
