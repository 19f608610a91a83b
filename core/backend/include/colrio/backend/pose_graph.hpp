#pragma once
// A pose graph: pose variables by Key, scalar variables (range biases) by Key in a key space of
// their own, and factors by stable FactorId. Weights (for GNC), the
// known-inlier flag and removal all refer to factor ids, never to positions in a container, so
// removing a factor leaves every other factor's id and weight where it was.
#include <cstdint>
#include <map>
#include <optional>
#include <set>
#include <variant>
#include <vector>

#include "colrio/backend/factors.hpp"

namespace colrio::backend {

using FactorId = std::uint64_t;
using Factor = std::variant<BetweenFactor, PriorFactor, RangeFactor, ScalarPriorFactor>;

struct FactorEntry {
  Factor factor;
  double weight = 1.0;        ///< GNC weight in [0, 1]; multiplies the factor's chi2
  bool known_inlier = false;  ///< never down-weighted by robust estimation (odometry, intra-robot loops)
};

class PoseGraph {
 public:
  // Variables.
  void insert(Key key, const Eigen::Isometry3d& pose);  ///< adds or overwrites
  bool contains(Key key) const { return poses_.count(key) != 0; }
  const Eigen::Isometry3d& pose(Key key) const;  ///< throws std::out_of_range for an unknown key
  void set_pose(Key key, const Eigen::Isometry3d& pose);
  const std::map<Key, Eigen::Isometry3d>& poses() const { return poses_; }
  /// Fixed poses are held constant by the optimiser (the gauge); none fixed means the first key is.
  void fix(Key key) { fixed_.insert(key); }
  void unfix(Key key) { fixed_.erase(key); }
  const std::set<Key>& fixed() const { return fixed_; }
  /// Scalar variables, always free (a prior factor gives each its scale).
  void insert_scalar(Key key, double value);  ///< adds or overwrites
  /// A new scalar variable at `mean` with its Gaussian prior (a known inlier); returns the prior's id.
  FactorId add_scalar_with_prior(Key key, double mean, double variance);
  bool contains_scalar(Key key) const { return scalars_.count(key) != 0; }
  double scalar(Key key) const;  ///< throws std::out_of_range for an unknown key
  void set_scalar(Key key, double value);
  const std::map<Key, double>& scalars() const { return scalars_; }

  // Factors. add() checks that the factor's pose and scalar keys exist (std::out_of_range) and
  // that its information is positive definite or its variance positive (std::invalid_argument),
  // and returns a new id, never reused.
  FactorId add(const Factor& factor, bool known_inlier = false);
  void remove(FactorId id);  ///< throws std::out_of_range for an unknown id
  bool contains_factor(FactorId id) const { return factors_.count(id) != 0; }
  const FactorEntry& entry(FactorId id) const;
  const Factor& factor(FactorId id) const { return entry(id).factor; }
  double weight(FactorId id) const { return entry(id).weight; }
  void set_weight(FactorId id, double weight);
  /// Multiplies a factor's information by `scale` > 0 (its variance divided by it), keeping its id
  /// and weight: a noise model re-estimated from the residuals (variance_components.hpp).
  void scale_information(FactorId id, double scale);
  const std::map<FactorId, FactorEntry>& factors() const { return factors_; }
  std::size_t num_factors() const { return factors_.size(); }

  /// chi2 = 1/2 sum over factors of e' Omega e (weights ignored), exactly as in
  /// ../shared/data/README.md. With `ids`, only over those factors.
  double chi2() const;
  double chi2(const std::vector<FactorId>& ids) const;
  /// The same with every term multiplied by its weight: what a weighted solve minimises.
  double weighted_chi2() const;
  /// Squared Mahalanobis distance e' Omega e of one factor at the current poses.
  double squared_mahalanobis(FactorId id) const;

 private:
  std::map<Key, Eigen::Isometry3d> poses_;
  std::set<Key> fixed_;
  std::map<Key, double> scalars_;
  std::map<FactorId, FactorEntry> factors_;
  FactorId next_id_ = 0;
};

/// Pose keys a factor touches (0 to 2).
std::vector<Key> factor_keys(const Factor& factor);
/// The scalar variable a factor touches, if any.
std::optional<Key> factor_scalar(const Factor& factor);
/// Residual dimension: 6 for pose factors, 1 for ranges and scalar priors.
int factor_dimension(const Factor& factor);

}  // namespace colrio::backend
