#pragma once
// Robust losses for the smoother's factors, as a plain description: the solver maps it to Ceres'
// loss functions, marginalisation to IRLS weights.

namespace colrio::odometry {

/// Robust loss on a factor's squared whitened residual s = |r|^2 (Ceres' convention rho(s)).
struct Loss {
  enum class Kind { Trivial, Huber, Cauchy };
  Kind kind = Kind::Trivial;
  double scale = 1.0;  ///< residual norm (in sigmas) where the loss starts to bend
  static Loss trivial() { return {}; }
  static Loss huber(double scale) { return {Kind::Huber, scale}; }
  static Loss cauchy(double scale) { return {Kind::Cauchy, scale}; }
  /// rho(s).
  double rho(double s) const;
  /// rho'(s): the weight a Gauss-Newton step gives the squared residual (1 for Trivial).
  double weight(double s) const;
};

}  // namespace colrio::odometry
