#include "colrio/eval/statistics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

using namespace colrio::eval;

TEST(Statistics, EvenCountUsesTheMeanOfTheMiddlePair) {
  const ErrorStatistics s = compute_statistics({4.0, 1.0, 3.0, 2.0});
  EXPECT_EQ(s.count, 4u);
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_DOUBLE_EQ(s.median, 2.5);
  EXPECT_DOUBLE_EQ(s.sse, 30.0);
  EXPECT_DOUBLE_EQ(s.rmse, std::sqrt(7.5));
  EXPECT_DOUBLE_EQ(s.stddev, std::sqrt(1.25));  // population, as numpy.std
  EXPECT_EQ(s.min, 1.0);
  EXPECT_EQ(s.max, 4.0);
}

TEST(Statistics, OddCountAndSingleValue) {
  const ErrorStatistics s = compute_statistics({5.0, 0.5, 2.0});
  EXPECT_EQ(s.median, 2.0);
  const ErrorStatistics one = compute_statistics({0.25});
  EXPECT_EQ(one.rmse, 0.25);
  EXPECT_EQ(one.median, 0.25);
  EXPECT_EQ(one.stddev, 0.0);
}

TEST(Statistics, RmseSquaredIsMeanSquaredPlusVariance) {
  std::vector<double> e;
  for (int i = 0; i < 1001; ++i) e.push_back(1000.0 + std::sin(0.1 * i));
  const ErrorStatistics s = compute_statistics(e);
  EXPECT_NEAR(s.rmse * s.rmse, s.mean * s.mean + s.stddev * s.stddev, 1e-7);
  EXPECT_GT(s.stddev, 0.5);  // no cancellation with a large mean
}

TEST(Statistics, RejectsEmptyAndNonFinite) {
  EXPECT_THROW(compute_statistics({}), std::invalid_argument);
  EXPECT_THROW(compute_statistics({1.0, std::numeric_limits<double>::quiet_NaN()}), std::invalid_argument);
}
