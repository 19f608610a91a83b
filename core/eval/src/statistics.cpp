#include "colrio/eval/statistics.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace colrio::eval {

ErrorStatistics compute_statistics(const std::vector<double>& errors) {
  if (errors.empty()) throw std::invalid_argument("error statistics of an empty set");
  ErrorStatistics s;
  s.count = errors.size();
  const double n = static_cast<double>(errors.size());
  // Long double sums: a few thousand squared errors of a few metres keep all 16 digits.
  long double sum = 0.0L;
  long double sse = 0.0L;
  for (std::size_t i = 0; i < errors.size(); ++i) {
    const double e = errors[i];
    if (!std::isfinite(e)) throw std::invalid_argument("error " + std::to_string(i) + " is not finite");
    sum += e;
    sse += static_cast<long double>(e) * e;
  }
  s.sse = static_cast<double>(sse);
  s.mean = static_cast<double>(sum / n);
  s.rmse = static_cast<double>(std::sqrt(sse / n));
  long double squared_deviation = 0.0L;  // two passes: no cancellation for large means
  for (double e : errors) squared_deviation += static_cast<long double>(e - s.mean) * (e - s.mean);
  s.stddev = static_cast<double>(std::sqrt(squared_deviation / n));

  std::vector<double> sorted = errors;
  std::sort(sorted.begin(), sorted.end());
  s.min = sorted.front();
  s.max = sorted.back();
  const std::size_t half = sorted.size() / 2;
  s.median = sorted.size() % 2 == 1 ? sorted[half] : 0.5 * (sorted[half - 1] + sorted[half]);
  return s;
}

}  // namespace colrio::eval
