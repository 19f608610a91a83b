#include "colrio/odometry/loss.hpp"

#include <cmath>

namespace colrio::odometry {

double Loss::weight(double s) const {
  switch (kind) {
    case Kind::Trivial: return 1.0;
    case Kind::Huber: {
      const double b = scale * scale;
      return s <= b ? 1.0 : std::sqrt(b / s);
    }
    case Kind::Cauchy: return 1.0 / (1.0 + s / (scale * scale));
  }
  return 1.0;
}

double Loss::rho(double s) const {
  const double b = scale * scale;
  switch (kind) {
    case Kind::Trivial: return s;
    case Kind::Huber: return s <= b ? s : 2.0 * std::sqrt(b * s) - b;
    case Kind::Cauchy: return b * std::log1p(s / b);
  }
  return s;
}

}  // namespace colrio::odometry
