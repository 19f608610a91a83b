// Retrieval on simulated data: a slice of ugv3_campus where ugv0 drives the street x = 0 south
// and ugv1 drives it north a little later (inter-robot revisits in the opposite direction), while
// ugv2 drives the street x = 60, 60 m away (no revisit there: whatever it matches is false).
// Keyframes every metre, in arrival order, go through the message form (robot encode, server
// decode), are queried, then inserted, as on the server.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "colrio/place/descriptor_message.hpp"
#include "colrio/place/place_database.hpp"
#include "colrio/sim/scenario.hpp"
#include "sim_keyframes.hpp"

namespace colrio::place {
namespace {

struct Slice {
  std::vector<testing::SimKeyframe> keyframes;  // clouds dropped after describing
  std::vector<ScanContext> descriptors;         // decoded on the "server"
  std::vector<std::vector<LateralAugmentation>> augmentations;
};

const Slice& campus_slice() {
  static const Slice slice = [] {
    const sim::Simulation sim(sim::load_scenario(std::string(COLRIO_SOURCE_DIR) + "/deploy/scenarios/ugv3_campus.yaml"));
    // Time windows read off the scenario's trajectories (robots start at t = 0).
    const struct { std::size_t robot; double begin, end; } windows[] = {
        {0, 115.0, 165.0},  // ugv0 on x = 0 from y = 42 south to y = -18
        {1, 130.0, 180.0},  // ugv1 on x = 0 from y = -32 north to y = 37
        {2, 220.0, 250.0},  // ugv2 on x = 60 from y = 42 south to y = -5
    };
    const ScanContextParams params;
    std::vector<testing::SimKeyframe> all;
    for (const auto& w : windows)
      testing::for_each_keyframe(sim, w.robot, w.begin, w.end, 1.0, [&](testing::SimKeyframe&& kf) { all.push_back(std::move(kf)); });
    testing::sort_by_arrival(all);
    Slice s;
    for (testing::SimKeyframe& kf : all) {
      s.descriptors.push_back(from_message(to_message(ScanContext::from_cloud(kf.cloud, params)), params));
      s.augmentations.push_back(augment_laterally(kf.cloud, params, default_lateral_offsets()));
      kf.cloud.clear();
      s.keyframes.push_back(std::move(kf));
    }
    return s;
  }();
  return slice;
}

double yaw_of(const Eigen::Isometry3d& T) { return std::atan2(T.linear()(1, 0), T.linear()(0, 0)); }

TEST(SimRetrieval, CampusRevisitsAreFoundAndOtherStreetsAreNot) {
  const Slice& s = campus_slice();
  ASSERT_GT(s.keyframes.size(), 150u);
  const QueryOptions options;  // defaults: 3 candidates, threshold 0.25, 50 keyframes / 30 s excluded
  const double revisit_radius = 5.0;
  PlaceDatabase db;
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::size_t> position;
  int revisit_queries = 0, recalled = 0, matches = 0, correct = 0, ugv2_matches = 0;
  std::vector<double> yaw_errors;
  for (std::size_t i = 0; i < s.keyframes.size(); ++i) {
    const testing::SimKeyframe& q = s.keyframes[i];
    const KeyframeKey key{q.robot, q.index};
    const auto candidates = db.query(s.descriptors[i], key, q.stamp, options);
    ASSERT_LE(candidates.size(), 3u);
    double nearest = 1e9;
    for (std::size_t j = 0; j < i; ++j)
      if (candidate_allowed(key, q.stamp, {s.keyframes[j].robot, s.keyframes[j].index}, s.keyframes[j].stamp, options))
        nearest = std::min(nearest, (s.keyframes[j].world_T_body.translation() - q.world_T_body.translation()).norm());
    const auto truth = [&](const PlaceCandidate& c) -> const testing::SimKeyframe& {
      return s.keyframes[position.at({c.key.robot, c.key.index})];
    };
    const auto is_revisit = [&](const PlaceCandidate& c) {
      return (truth(c).world_T_body.translation() - q.world_T_body.translation()).norm() <= revisit_radius;
    };
    if (nearest <= revisit_radius) {
      ++revisit_queries;
      bool found = false;
      for (const auto& c : candidates) found = found || is_revisit(c);
      recalled += found;
    }
    if (!candidates.empty()) {
      ++matches;
      ugv2_matches += q.robot == 2;
      if (is_revisit(candidates[0])) {
        ++correct;
        const double true_yaw = yaw_of(truth(candidates[0]).world_T_body.inverse() * q.world_T_body);
        yaw_errors.push_back(std::abs(std::remainder(candidates[0].yaw - true_yaw, 2.0 * M_PI)));
      }
    }
    PlaceKeyframe k;
    k.key = key;
    k.stamp = q.stamp;
    k.descriptor = s.descriptors[i];
    k.augmentations = s.augmentations[i];
    db.insert(std::move(k));
    position[{q.robot, q.index}] = i;
  }
  std::printf("campus slice: %zu keyframes, recall@3 %d/%d, precision %d/%d, ugv2 matches %d, yaw errors %zu\n",
              s.keyframes.size(), recalled, revisit_queries, correct, matches, ugv2_matches, yaw_errors.size());
  // ugv1 comes north over the stretch ugv0 drove south a few seconds earlier, and ugv0 then
  // meets what ugv1 drove: revisits in the opposite direction, recalled nearly always.
  ASSERT_GT(revisit_queries, 50);
  EXPECT_GE(static_cast<double>(recalled) / revisit_queries, 0.9) << recalled << " of " << revisit_queries;
  // Precision: the top candidate below the threshold is a true revisit; the other street matches nothing.
  EXPECT_GE(static_cast<double>(correct) / matches, 0.98) << correct << " of " << matches;
  EXPECT_EQ(ugv2_matches, 0);
  // The yaw from the column shift is within a sector (6 degrees) of the truth, usually much better.
  ASSERT_FALSE(yaw_errors.empty());
  std::sort(yaw_errors.begin(), yaw_errors.end());
  EXPECT_LT(yaw_errors[yaw_errors.size() / 2], 3.0 * M_PI / 180.0);
  EXPECT_LT(yaw_errors[yaw_errors.size() * 9 / 10], 6.0 * M_PI / 180.0);
}

}  // namespace
}  // namespace colrio::place
