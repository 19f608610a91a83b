// The server's memory per keyframe: the slope over the second half of the mission's keyframes.
#include <gtest/gtest.h>

#include "memory_growth.hpp"

using colrio::server::memory_per_keyframe;

TEST(MemoryGrowth, SlopeOfTheSecondHalfLeavesTheStartupGrowthOut) {
  // 30 MB at start, a further 20 MB while the first 100 keyframes fill the pools, then 40 kB per
  // keyframe to 1000 keyframes, sampled every 7 keyframes with +-2 kB of noise.
  std::vector<std::pair<std::size_t, std::uint64_t>> samples{{0, 30'000'000}};
  for (std::size_t k = 1; k <= 1000; k += 7) {
    const double base = 30e6 + (k < 100 ? 2e5 * k : 20e6 + 4e4 * (k - 100));
    samples.emplace_back(k, static_cast<std::uint64_t>(base + (k % 3 == 0 ? 2e3 : -2e3)));
  }
  const auto slope = memory_per_keyframe(samples);
  ASSERT_TRUE(slope);
  EXPECT_NEAR(*slope, 4e4, 100.0);
  // The growth since the start over the keyframes would have said 56 kB.
  EXPECT_NEAR(double(samples.back().second - samples.front().second) / double(samples.back().first), 5.6e4, 1e3);
}

TEST(MemoryGrowth, TooFewKeyframesGiveNoFigure) {
  EXPECT_FALSE(memory_per_keyframe({}));
  EXPECT_FALSE(memory_per_keyframe({{0, 1000}, {0, 2000}}));
  EXPECT_FALSE(memory_per_keyframe({{10, 1000}, {10, 2000}, {10, 3000}}));  // one keyframe count
  const auto two = memory_per_keyframe({{5, 1000}, {10, 2000}, {20, 4000}});
  ASSERT_TRUE(two);
  EXPECT_NEAR(*two, 200.0, 1e-9);
}
