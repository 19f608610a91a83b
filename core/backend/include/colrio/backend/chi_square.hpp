#pragma once
// Chi-square distribution helpers for gating squared Mahalanobis distances.

namespace colrio::backend {

/// P(X <= x) for X ~ chi-square(dof), via the regularised lower incomplete gamma function.
double chi_square_cdf(double x, int dof);

/// The x with chi_square_cdf(x, dof) == p, for p in (0, 1); throws std::invalid_argument otherwise.
double chi_square_quantile(double p, int dof);

}  // namespace colrio::backend
