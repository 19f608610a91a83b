#pragma once
// Summary statistics of a set of errors, defined exactly as evo (numpy) defines them.
#include <cstddef>
#include <vector>

namespace colrio::eval {

struct ErrorStatistics {
  double rmse = 0.0;    ///< sqrt(sse / count)
  double mean = 0.0;
  double median = 0.0;  ///< middle value; mean of the two middle values for an even count
  double stddev = 0.0;  ///< population standard deviation (numpy.std, ddof = 0); "std" in JSON
  double min = 0.0;
  double max = 0.0;
  double sse = 0.0;     ///< sum of squared errors
  std::size_t count = 0;
};

/// Throws std::invalid_argument for an empty set or a non-finite error.
ErrorStatistics compute_statistics(const std::vector<double>& errors);

}  // namespace colrio::eval
