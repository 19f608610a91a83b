#include "colrio/odometry/marginalization.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include <Eigen/Eigenvalues>

namespace colrio::odometry {

MarginalizationResult marginalize(FactorGraph& graph, Key key) {
  (void)graph.state(key);  // throws for an unknown key
  MarginalizationResult result;

  // Tangent layout: the removed state first, then the separator in key order.
  std::map<Key, int> offset;
  offset[key] = 0;
  std::vector<const GraphFactor*> touching;
  for (const GraphFactor& f : graph.factors()) {
    if (std::find(f.keys.begin(), f.keys.end(), key) == f.keys.end()) continue;
    touching.push_back(&f);
    for (Key k : f.keys) offset.emplace(k, 0);
  }
  std::vector<Key> separator;
  for (auto& [k, o] : offset)
    if (k != key) separator.push_back(k);
  int next = 15;
  for (Key k : separator) {
    offset[k] = next;
    next += 15;
  }
  const int n = next;

  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
  for (const GraphFactor* f : touching) {
    Jacobians J;
    Eigen::VectorXd r = f->evaluate(graph.refs(*f), &J);
    const double w = std::sqrt(f->loss.weight(r.squaredNorm()));
    r *= w;
    for (std::size_t a = 0; a < f->keys.size(); ++a) {
      const int oa = offset[f->keys[a]];
      const Eigen::MatrixXd Ja = w * J[a];
      b.segment(oa, 15) += Ja.transpose() * r;
      for (std::size_t c = 0; c < f->keys.size(); ++c)
        H.block(oa, offset[f->keys[c]], 15, 15) += Ja.transpose() * (w * J[c]);
    }
  }
  result.factors_folded = touching.size();
  result.separator = separator.size();

  if (!separator.empty()) {
    const int s = n - 15;
    // Pseudo-inverse of the removed block (positive semi-definite, possibly rank deficient).
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> em(H.topLeftCorner(15, 15));
    const double em_max = std::max(em.eigenvalues().maxCoeff(), 0.0);
    Eigen::VectorXd inv = Eigen::VectorXd::Zero(15);
    for (int i = 0; i < 15; ++i)
      if (em.eigenvalues()[i] > 1e-12 * em_max) inv[i] = 1.0 / em.eigenvalues()[i];
    const Eigen::MatrixXd Hmm_inv = em.eigenvectors() * inv.asDiagonal() * em.eigenvectors().transpose();
    const Eigen::MatrixXd Hsm = H.bottomLeftCorner(s, 15);
    Eigen::MatrixXd Hs = H.bottomRightCorner(s, s) - Hsm * Hmm_inv * Hsm.transpose();
    const Eigen::VectorXd bs = b.tail(s) - Hsm * Hmm_inv * b.head(15);
    Hs = 0.5 * (Hs + Hs.transpose());

    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Hs);
    const double es_max = std::max(es.eigenvalues().maxCoeff(), 0.0);
    std::vector<int> kept;
    for (int i = 0; i < s; ++i)
      if (es.eigenvalues()[i] > 1e-12 * es_max) kept.push_back(i);
    MarginalPrior prior;
    prior.J.resize(static_cast<Eigen::Index>(kept.size()), s);
    prior.r0.resize(static_cast<Eigen::Index>(kept.size()));
    for (std::size_t row = 0; row < kept.size(); ++row) {
      const double lambda = es.eigenvalues()[kept[row]];
      const Eigen::VectorXd v = es.eigenvectors().col(kept[row]);
      prior.J.row(static_cast<Eigen::Index>(row)) = std::sqrt(lambda) * v.transpose();
      prior.r0[static_cast<Eigen::Index>(row)] = v.dot(bs) / std::sqrt(lambda);
    }
    for (Key k : separator) prior.linearisation.push_back(graph.state(k));
    result.prior_rank = static_cast<int>(kept.size());
    graph.remove_state(key);
    if (!kept.empty()) graph.add("marginal_prior", separator, std::move(prior));
  } else {
    graph.remove_state(key);
  }
  return result;
}

}  // namespace colrio::odometry
