#include "colrio/backend/pose_graph.hpp"

#include <cmath>

#include <Eigen/Cholesky>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace colrio::backend {

std::vector<Key> factor_keys(const Factor& factor) {
  if (const auto* b = std::get_if<BetweenFactor>(&factor)) return {b->from, b->to};
  if (const auto* p = std::get_if<PriorFactor>(&factor)) return {p->key};
  if (const auto* r = std::get_if<RangeFactor>(&factor)) return {r->from, r->to};
  return {};
}

std::optional<Key> factor_scalar(const Factor& factor) {
  if (const auto* r = std::get_if<RangeFactor>(&factor)) return r->bias;
  if (const auto* p = std::get_if<ScalarPriorFactor>(&factor)) return p->key;
  return std::nullopt;
}

int factor_dimension(const Factor& factor) {
  return std::holds_alternative<BetweenFactor>(factor) || std::holds_alternative<PriorFactor>(factor) ? 6 : 1;
}

void PoseGraph::insert(Key key, const Eigen::Isometry3d& pose) { poses_[key] = pose; }

const Eigen::Isometry3d& PoseGraph::pose(Key key) const {
  const auto it = poses_.find(key);
  if (it == poses_.end()) throw std::out_of_range("PoseGraph: unknown key " + std::to_string(key));
  return it->second;
}

void PoseGraph::set_pose(Key key, const Eigen::Isometry3d& pose) {
  const auto it = poses_.find(key);
  if (it == poses_.end()) throw std::out_of_range("PoseGraph: unknown key " + std::to_string(key));
  it->second = pose;
}

void PoseGraph::insert_scalar(Key key, double value) { scalars_[key] = value; }

FactorId PoseGraph::add_scalar_with_prior(Key key, double mean, double variance) {
  insert_scalar(key, mean);
  return add(ScalarPriorFactor{key, mean, variance}, /*known_inlier=*/true);
}

double PoseGraph::scalar(Key key) const {
  const auto it = scalars_.find(key);
  if (it == scalars_.end()) throw std::out_of_range("PoseGraph: unknown scalar key " + std::to_string(key));
  return it->second;
}

void PoseGraph::set_scalar(Key key, double value) {
  const auto it = scalars_.find(key);
  if (it == scalars_.end()) throw std::out_of_range("PoseGraph: unknown scalar key " + std::to_string(key));
  it->second = value;
}

FactorId PoseGraph::add(const Factor& factor, bool known_inlier) {
  for (const Key k : factor_keys(factor))
    if (!contains(k)) throw std::out_of_range("PoseGraph::add: factor refers to unknown key " + std::to_string(k));
  if (const auto s = factor_scalar(factor); s && !contains_scalar(*s))
    throw std::out_of_range("PoseGraph::add: factor refers to unknown scalar key " + std::to_string(*s));
  // The solver takes square roots of these: reject what has none.
  auto positive_definite = [](const Matrix6d& m) { return Eigen::LLT<Matrix6d>(m).info() == Eigen::Success; };
  if (const auto* b = std::get_if<BetweenFactor>(&factor); b && !positive_definite(b->information))
    throw std::invalid_argument("PoseGraph::add: between factor information is not positive definite");
  if (const auto* p = std::get_if<PriorFactor>(&factor); p && !positive_definite(p->information))
    throw std::invalid_argument("PoseGraph::add: prior factor information is not positive definite");
  if (const auto* r = std::get_if<RangeFactor>(&factor); r && !(r->variance > 0.0 && std::isfinite(r->range)))
    throw std::invalid_argument("PoseGraph::add: range factor needs a finite range and a positive variance");
  if (const auto* p = std::get_if<ScalarPriorFactor>(&factor); p && !(p->variance > 0.0 && std::isfinite(p->mean)))
    throw std::invalid_argument("PoseGraph::add: scalar prior needs a finite mean and a positive variance");
  const FactorId id = next_id_++;
  factors_.emplace(id, FactorEntry{factor, 1.0, known_inlier});
  return id;
}

void PoseGraph::remove(FactorId id) {
  if (factors_.erase(id) == 0) throw std::out_of_range("PoseGraph::remove: unknown factor id " + std::to_string(id));
}

const FactorEntry& PoseGraph::entry(FactorId id) const {
  const auto it = factors_.find(id);
  if (it == factors_.end()) throw std::out_of_range("PoseGraph: unknown factor id " + std::to_string(id));
  return it->second;
}

void PoseGraph::scale_information(FactorId id, double scale) {
  if (!(scale > 0.0 && std::isfinite(scale)))
    throw std::invalid_argument("PoseGraph::scale_information: scale must be positive and finite");
  const auto it = factors_.find(id);
  if (it == factors_.end()) throw std::out_of_range("PoseGraph: unknown factor id " + std::to_string(id));
  std::visit(
      [scale](auto& f) {
        using T = std::decay_t<decltype(f)>;
        if constexpr (std::is_same_v<T, BetweenFactor> || std::is_same_v<T, PriorFactor>)
          f.information *= scale;
        else
          f.variance /= scale;
      },
      it->second.factor);
}

void PoseGraph::set_weight(FactorId id, double weight) {
  const auto it = factors_.find(id);
  if (it == factors_.end()) throw std::out_of_range("PoseGraph: unknown factor id " + std::to_string(id));
  if (!(weight >= 0.0 && weight <= 1.0)) throw std::invalid_argument("PoseGraph::set_weight: weight outside [0, 1]");
  it->second.weight = weight;
}

double PoseGraph::squared_mahalanobis(FactorId id) const {
  const Factor& f = factor(id);
  if (const auto* b = std::get_if<BetweenFactor>(&f)) return b->squared_mahalanobis(pose(b->from), pose(b->to));
  if (const auto* p = std::get_if<PriorFactor>(&f)) return p->squared_mahalanobis(pose(p->key));
  if (const auto* r = std::get_if<RangeFactor>(&f))
    return r->squared_mahalanobis(pose(r->from), pose(r->to), r->bias ? scalar(*r->bias) : 0.0);
  const auto& s = std::get<ScalarPriorFactor>(f);
  return s.squared_mahalanobis(scalar(s.key));
}

double PoseGraph::chi2() const {
  double sum = 0.0;
  for (const auto& [id, e] : factors_) sum += squared_mahalanobis(id);
  return 0.5 * sum;
}

double PoseGraph::chi2(const std::vector<FactorId>& ids) const {
  double sum = 0.0;
  for (const FactorId id : ids) sum += squared_mahalanobis(id);
  return 0.5 * sum;
}

double PoseGraph::weighted_chi2() const {
  double sum = 0.0;
  for (const auto& [id, e] : factors_) sum += e.weight * squared_mahalanobis(id);
  return 0.5 * sum;
}

}  // namespace colrio::backend
