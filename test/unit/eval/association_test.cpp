#include "colrio/eval/association.hpp"

#include <gtest/gtest.h>

using namespace colrio::eval;

namespace {

std::vector<std::size_t> v(std::initializer_list<std::size_t> l) { return l; }

}  // namespace

TEST(Association, ByIndexPairsEqualLengths) {
  const Association a = associate_by_index(4, 4);
  EXPECT_EQ(a.gt, v({0, 1, 2, 3}));
  EXPECT_EQ(a.est, v({0, 1, 2, 3}));
  EXPECT_THROW(associate_by_index(4, 3), std::invalid_argument);
}

TEST(Association, NearestWithinTolerance) {
  const std::vector<double> gt{0.0, 1.0, 2.0, 3.0, 4.0};
  const std::vector<double> est{0.004, 0.996, 2.02, 2.995, 4.5};
  const Association a = associate_by_time(gt, est, 0.01);
  EXPECT_EQ(a.est, v({0, 1, 3}));  // 2.02 is 0.02 away, 4.5 is beyond the end
  EXPECT_EQ(a.gt, v({0, 1, 3}));
  const Association wide = associate_by_time(gt, est, 0.5);
  EXPECT_EQ(wide.est, v({0, 1, 2, 3, 4}));
  EXPECT_EQ(wide.gt, v({0, 1, 2, 3, 4}));
}

TEST(Association, GapsInGroundTruthLeaveEstimatesUnpaired) {
  // Ground truth at 10 Hz with a dropout between 1.0 and 3.0 s; the estimate at 5 Hz throughout.
  std::vector<double> gt;
  for (int i = 0; i <= 50; ++i) {
    const double t = 0.1 * i;
    if (t > 1.05 && t < 2.95) continue;
    gt.push_back(t);
  }
  std::vector<double> est;
  for (int i = 0; i <= 25; ++i) est.push_back(0.2 * i + 0.003);
  const Association a = associate_by_time(gt, est, 0.01);
  ASSERT_EQ(a.size(), 26u - 9u);  // estimates at 1.2 ... 2.8 s fall in the gap
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_NEAR(gt[a.gt[k]], est[a.est[k]], 0.01);
    EXPECT_FALSE(est[a.est[k]] > 1.1 && est[a.est[k]] < 2.9);
  }
}

TEST(Association, GapsInEstimateAndOffsetsBeyondTheEnds) {
  const std::vector<double> gt{1.0, 2.0, 3.0, 4.0, 5.0, 6.0};
  const std::vector<double> est{0.5, 1.0, 5.0, 6.0, 6.2};
  const Association a = associate_by_time(gt, est, 0.1);
  EXPECT_EQ(a.est, v({1, 2, 3}));
  EXPECT_EQ(a.gt, v({0, 4, 5}));
}

TEST(Association, EachGroundTruthPoseIsUsedOnceByTheClosestEstimate) {
  const std::vector<double> gt{0.0, 1.0, 2.0};
  const std::vector<double> est{0.96, 0.99, 1.03, 2.0};
  const Association a = associate_by_time(gt, est, 0.05);
  EXPECT_EQ(a.gt, v({1, 2}));
  EXPECT_EQ(a.est, v({1, 3}));
}

TEST(Association, TieGoesToTheEarlierPoseAndEmptyInputsGiveNothing) {
  const Association a = associate_by_time({0.0, 1.0}, {0.5}, 0.5);
  EXPECT_EQ(a.gt, v({0}));
  EXPECT_TRUE(associate_by_time({}, {1.0, 2.0}, 1.0).empty());
  EXPECT_TRUE(associate_by_time({1.0, 2.0}, {}, 1.0).empty());
  EXPECT_THROW(associate_by_time({1.0}, {1.0}, -1.0), std::invalid_argument);
  EXPECT_EQ(parse_matching("index"), Matching::index);
  EXPECT_THROW(parse_matching("stamp"), std::invalid_argument);
}
