// SwarmMapper fed keyframes without their clouds (MapperKeyframe) and the clouds later
// (add_cloud), as a robot on a bad radio sends them: the same result when each cloud follows its
// keyframe at once, keyframes in the graph before their clouds, loops once the clouds are in, a
// cloud that never comes, what add_cloud refuses, and the height above ground from a later cloud.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <optional>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "../place/sim_keyframes.hpp"
#include "colrio/backend/swarm_mapper.hpp"
#include "colrio/lidar/voxel_grid.hpp"
#include "colrio/place/scan_context.hpp"
#include "colrio/sim/scenario.hpp"
#include "colrio/sim/simulator.hpp"

namespace colrio::backend {
namespace {

// ugv3_campus's ugv0 drives west along y = 0 from x = -20 at its start and back east along it at
// its end: its first and last 30 s, keyframes a metre apart, each with its cloud at the
// odometry's 0.5 m scan voxel and the descriptor of that cloud, with a small odometry error per
// step. The middle of the run is left out; the indices jump by 1000 there, as the keyframes the
// robot took in between would make them.
struct Revisit {
  std::vector<MapperKeyframe> keyframes;  // in arrival order, one a second at most
  SwarmMapperConfig config;
};

const Revisit& revisit() {
  static const Revisit r = [] {
    const sim::Simulation sim(sim::load_scenario(std::string(COLRIO_SOURCE_DIR) + "/deploy/scenarios/ugv3_campus.yaml"));
    Revisit out;
    out.config.ranges = false;
    out.config.verification.sensor_origin = sim.scenario().robots.front().stated_body_T_lidar.translation();
    const double end = sim.trajectory(0).end_time();
    std::mt19937 rng(5);
    std::normal_distribution<double> unit(0.0, 1.0);
    const place::ScanContextParams params;
    std::optional<Eigen::Isometry3d> origin, last_truth;
    Eigen::Isometry3d odom = Eigen::Isometry3d::Identity();
    for (const auto& [begin, finish, first_index] : {std::make_tuple(0.0, 30.0, 0u), std::make_tuple(end - 30.0, end, 1000u)})
      place::testing::for_each_keyframe(sim, 0, begin, finish, 1.0, [&](place::testing::SimKeyframe&& kf) {
        if (!origin) {  // gravity-aligned at the first pose, with its heading: where the odometry starts
          const Eigen::Matrix3d& R = kf.world_T_body.linear();
          origin = Eigen::Isometry3d::Identity();
          origin->linear() = Eigen::AngleAxisd(std::atan2(R(1, 0), R(0, 0)), Eigen::Vector3d::UnitZ()).toRotationMatrix();
          origin->translation() = kf.world_T_body.translation();
          odom = origin->inverse() * kf.world_T_body;
        } else {
          Eigen::Isometry3d step = last_truth->inverse() * kf.world_T_body;
          step.translation() += 0.003 * Eigen::Vector3d(unit(rng), unit(rng), unit(rng));
          step.linear() = step.linear() * Eigen::AngleAxisd(0.0003 * unit(rng), Eigen::Vector3d::UnitZ()).toRotationMatrix();
          odom = odom * step;
        }
        last_truth = kf.world_T_body;
        MapperKeyframe m;
        m.robot = 0;
        m.session = 1;
        m.index = first_index + kf.index;
        m.stamp = kf.stamp;
        m.odom_T_body = odom;
        m.cloud = lidar::voxel_downsample(kf.cloud, 0.5);
        m.descriptor = place::ScanContext::from_cloud(m.cloud, params);
        out.keyframes.push_back(std::move(m));
      });
    return out;
  }();
  return r;
}

/// How the clouds travel: with their keyframes (nullopt), or each `cloud_delay_s` after it
/// (0: right after its keyframe); the clouds of `dropped` indices never come.
struct CloudTiming {
  std::optional<double> cloud_delay_s;
  std::set<std::uint32_t> dropped;
};

/// A keyframe's cloud as add_cloud takes it.
MapperCloud cloud_of(const MapperKeyframe& kf) {
  return MapperCloud{kf.robot, kf.session, kf.index, kf.cloud, kf.coded_cloud, std::nullopt};
}

/// Every second, as the server: the keyframes that arrived, each followed by the clouds due by
/// then, then update(); on until every cloud is in, then finish(). `after_update` sees the mapper
/// after each update.
void feed(SwarmMapper& mapper, const CloudTiming& timing,
          const std::function<void(const SwarmMapper&)>& after_update = nullptr) {
  const std::vector<MapperKeyframe>& keyframes = revisit().keyframes;
  std::size_t k = 0, c = 0;  // keyframes added, clouds come (or dropped)
  const auto add_clouds_due = [&](double now) {
    for (; c < k && keyframes[c].stamp + *timing.cloud_delay_s <= now; ++c)
      if (!timing.dropped.count(keyframes[c].index)) mapper.add_cloud(cloud_of(keyframes[c]));
  };
  for (double now = keyframes.front().stamp; k < keyframes.size() || (timing.cloud_delay_s && c < k); now += 1.0) {
    while (k < keyframes.size() && keyframes[k].stamp <= now) {
      MapperKeyframe kf = keyframes[k++];
      if (timing.cloud_delay_s) kf.cloud = {};
      mapper.add_keyframe(std::move(kf));
      if (timing.cloud_delay_s) add_clouds_due(now);
    }
    if (timing.cloud_delay_s) add_clouds_due(now);
    mapper.update();
    if (after_update) after_update(mapper);
  }
  mapper.finish();
}

double largest_difference(const std::vector<TrajectoryEstimate>& a, const std::vector<TrajectoryEstimate>& b) {
  EXPECT_EQ(a.size(), b.size());
  double largest = 0.0;
  for (std::size_t t = 0; t < std::min(a.size(), b.size()); ++t) {
    EXPECT_EQ(a[t].indices, b[t].indices);
    for (std::size_t i = 0; i < std::min(a[t].world_T_body.size(), b[t].world_T_body.size()); ++i)
      largest = std::max(largest, (a[t].world_T_body[i].matrix() - b[t].world_T_body[i].matrix()).cwiseAbs().maxCoeff());
  }
  return largest;
}

/// The keyframe indices at the ends of the graph's loop factors (between factors other than the
/// odometry's, which joins each keyframe to the one sent before it; one trajectory here).
std::set<std::uint32_t> loop_ends(const SwarmMapper& mapper) {
  std::set<std::pair<std::uint32_t, std::uint32_t>> odometry;
  const auto& keyframes = revisit().keyframes;
  for (std::size_t i = 1; i < keyframes.size(); ++i) odometry.emplace(keyframes[i - 1].index, keyframes[i].index);
  std::set<std::uint32_t> ends;
  for (const auto& [id, entry] : mapper.graph().factors())
    if (const auto* b = std::get_if<BetweenFactor>(&entry.factor)) {
      const std::uint32_t from = index_of_key(b->from), to = index_of_key(b->to);
      if (odometry.count({from, to})) continue;
      ends.insert(from);
      ends.insert(to);
    }
  return ends;
}

TEST(CloudAfterKeyframe, EachCloudRightAfterItsKeyframeGivesTheSameEstimatesAndLoops) {
  SwarmMapper together(revisit().config), apart(revisit().config);
  feed(together, {});
  feed(apart, {0.0, {}});
  const MapperCounters &a = together.counters(), &b = apart.counters();
  std::printf("%zu keyframes, %zu candidates, %zu verified, %zu intra-robot loops accepted\n", a.keyframes,
              a.candidates, a.verified, a.intra_accepted);
  ASSERT_GT(a.intra_accepted, 0u);  // the street's revisit closes loops
  EXPECT_EQ(b.candidates, a.candidates);
  EXPECT_EQ(b.verified, a.verified);
  EXPECT_EQ(b.intra_accepted, a.intra_accepted);
  EXPECT_EQ(b.intra_rejected, a.intra_rejected);
  EXPECT_EQ(loop_ends(apart), loop_ends(together));
  EXPECT_LE(largest_difference(apart.estimates(), together.estimates()), 1e-9);
  EXPECT_EQ(b.clouds_late, a.keyframes);
  EXPECT_EQ(b.keyframes_awaiting_cloud, 0u);
  EXPECT_EQ(a.clouds_late, 0u);
}

TEST(CloudAfterKeyframe, KeyframesAreInTheGraphAtOnceAndTheirLoopsComeWithTheClouds) {
  constexpr double kDelay = 5.0;  // s: five updates
  SwarmMapper together(revisit().config), late(revisit().config);
  feed(together, {});
  std::size_t updates_with_waiting_clouds = 0;
  feed(late, {kDelay, {}}, [&](const SwarmMapper& m) {
    const MapperCounters& c = m.counters();
    EXPECT_EQ(c.keyframes_awaiting_cloud, c.keyframes - c.clouds_late);
    updates_with_waiting_clouds += c.keyframes_awaiting_cloud > 0;
    // Every keyframe received is estimated, the newest ones from the odometry alone: none of
    // them has its cloud yet, so no loop touches them.
    const std::vector<TrajectoryEstimate> e = m.estimates();
    ASSERT_EQ(e.size(), 1u);
    ASSERT_EQ(e[0].world_T_body.size(), c.keyframes);
    const std::vector<MapperKeyframe>& sent = revisit().keyframes;
    if (c.keyframes_awaiting_cloud > 0 && c.intra_accepted == 0) {
      for (std::size_t i = 0; i < c.keyframes; ++i)
        EXPECT_LT((e[0].world_T_body[i].matrix() - sent[i].odom_T_body.matrix()).cwiseAbs().maxCoeff(), 1e-6);
    }
  });
  EXPECT_GE(updates_with_waiting_clouds, 5u);
  const MapperCounters& c = late.counters();
  std::printf("late clouds: %zu candidates, %zu verified, %zu loops accepted (with their keyframes: %zu)\n",
              c.candidates, c.verified, c.intra_accepted, together.counters().intra_accepted);
  ASSERT_GT(together.counters().intra_accepted, 0u);
  EXPECT_GT(c.intra_accepted, 0u);
  EXPECT_EQ(c.clouds_late, c.keyframes);
  EXPECT_EQ(c.keyframes_awaiting_cloud, 0u);
}

TEST(CloudAfterKeyframe, AKeyframeWhoseCloudNeverComesIsInTheGraphButNeverInALoop) {
  // Keyframe 0's cloud, and every other one on the way back along the street.
  CloudTiming timing{2.0, {0}};
  for (const MapperKeyframe& kf : revisit().keyframes)
    if (kf.index >= 1000 && kf.index % 2 == 0) timing.dropped.insert(kf.index);
  SwarmMapper every_cloud(revisit().config), mapper(revisit().config);
  feed(every_cloud, {});
  std::size_t dropped_loop_ends = 0;  // keyframes whose loops are lost with their clouds
  for (const std::uint32_t end : loop_ends(every_cloud)) dropped_loop_ends += timing.dropped.count(end);
  ASSERT_GT(dropped_loop_ends, 0u);
  ASSERT_NO_THROW(feed(mapper, timing));
  const MapperCounters& c = mapper.counters();
  EXPECT_EQ(c.keyframes, revisit().keyframes.size());
  EXPECT_EQ(c.keyframes_awaiting_cloud, timing.dropped.size());
  EXPECT_EQ(c.clouds_late, c.keyframes - timing.dropped.size());
  ASSERT_EQ(mapper.estimates().size(), 1u);
  EXPECT_EQ(mapper.estimates()[0].world_T_body.size(), c.keyframes);
  const std::set<std::uint32_t> ends = loop_ends(mapper);
  EXPECT_GT(c.intra_accepted, 0u);  // the keyframes with clouds still close the loop
  EXPECT_FALSE(ends.empty());
  for (const std::uint32_t dropped : timing.dropped) EXPECT_EQ(ends.count(dropped), 0u) << "keyframe " << dropped;
  EXPECT_FALSE(mapper.merged_map(0.5).empty());
}

// A robot's keyframes 1 m apart along x, each cloud a 21 x 21 m grid of the flat ground 0.5 m
// below its body and a wall post, as test_swarm_alignment.cpp's.
MapperKeyframe grid_keyframe(std::uint32_t index) {
  MapperKeyframe kf;
  kf.robot = 3;
  kf.session = 1;
  kf.index = index;
  kf.stamp = index;
  kf.odom_T_body.translation() = Eigen::Vector3d(index, 0.0, 0.0);
  return kf;
}
geometry::PointCloud ground_grid(double height) {
  geometry::PointCloud cloud;
  for (int x = -10; x <= 10; ++x)
    for (int y = -10; y <= 10; ++y) cloud.xyz.emplace_back(float(x), float(y), float(-height));
  for (int z = 0; z < 40; ++z) cloud.xyz.emplace_back(3.0f, 0.0f, float(-height + 0.1 * z));
  return cloud;
}

TEST(CloudAfterKeyframe, AddCloudRefusesUnknownKeyframesSecondCloudsEmptyCloudsAndOlderOnesAndChangesNothing) {
  SwarmMapper mapper;
  for (std::uint32_t i = 0; i < 4; ++i) mapper.add_keyframe(grid_keyframe(i));
  mapper.add_cloud(MapperCloud{3, 1, 2, ground_grid(0.5), {}, std::nullopt});
  mapper.update();
  const MapperCounters before = mapper.counters();
  const std::vector<TrajectoryEstimate> estimates = mapper.estimates();
  const geometry::PointCloud map = mapper.merged_map(0.5);
  const auto refusal = [&](MapperCloud cloud) {
    try {
      mapper.add_cloud(std::move(cloud));
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  const std::string unknown_robot = refusal({4, 1, 0, ground_grid(0.5), {}, std::nullopt});
  const std::string unknown_session = refusal({3, 2, 0, ground_grid(0.5), {}, std::nullopt});
  const std::string unknown_index = refusal({3, 1, 9, ground_grid(0.5), {}, std::nullopt});
  const std::string second = refusal({3, 1, 2, ground_grid(0.5), {}, std::nullopt});
  const std::string empty = refusal({3, 1, 3, {}, {}, std::nullopt});
  const std::string older = refusal({3, 1, 1, ground_grid(0.5), {}, std::nullopt});
  EXPECT_NE(unknown_robot.find("robot 4 session 1 keyframe 0: unknown keyframe"), std::string::npos) << unknown_robot;
  EXPECT_NE(unknown_session.find("robot 3 session 2 keyframe 0: unknown keyframe"), std::string::npos) << unknown_session;
  EXPECT_NE(unknown_index.find("keyframe 9: unknown keyframe"), std::string::npos) << unknown_index;
  EXPECT_NE(second.find("keyframe 2: the keyframe has its cloud already"), std::string::npos) << second;
  EXPECT_NE(empty.find("keyframe 3: empty cloud"), std::string::npos) << empty;
  EXPECT_NE(older.find("keyframe 1: before keyframe 2"), std::string::npos) << older;

  const MapperCounters& after = mapper.counters();
  EXPECT_EQ(after.keyframes_awaiting_cloud, 3u);
  EXPECT_EQ(after.keyframes_awaiting_cloud, before.keyframes_awaiting_cloud);
  EXPECT_EQ(after.clouds_late, before.clouds_late);
  EXPECT_EQ(after.clouds_late, 1u);
  EXPECT_EQ(after.keyframes, before.keyframes);
  EXPECT_EQ(largest_difference(mapper.estimates(), estimates), 0.0);
  EXPECT_EQ(mapper.merged_map(0.5).size(), map.size());
  // Still open for the next cloud in order.
  EXPECT_NO_THROW(mapper.add_cloud(MapperCloud{3, 1, 3, ground_grid(0.5), {}, std::nullopt}));
  EXPECT_EQ(mapper.counters().keyframes_awaiting_cloud, 2u);
  EXPECT_EQ(mapper.counters().clouds_late, 2u);
}

TEST(CloudAfterKeyframe, TheMergedMapHoldsOnlyTheKeyframesThatHaveTheirClouds) {
  SwarmMapper mapper;
  for (std::uint32_t i = 0; i < 3; ++i) mapper.add_keyframe(grid_keyframe(i));
  mapper.update();
  EXPECT_TRUE(mapper.merged_map(0.5).empty());
  mapper.add_cloud(MapperCloud{3, 1, 1, ground_grid(0.5), {}, std::nullopt});
  // Keyframe 1's grid, from x = -9 to 11 (keyframe 0's would reach -10, keyframe 2's 12).
  const geometry::PointCloud map = mapper.merged_map(0.5);
  ASSERT_FALSE(map.empty());
  const auto [lowest, highest] = std::minmax_element(
      map.xyz.begin(), map.xyz.end(), [](const Eigen::Vector3f& p, const Eigen::Vector3f& q) { return p.x() < q.x(); });
  EXPECT_NEAR(lowest->x(), -9.0f, 0.25f);
  EXPECT_NEAR(highest->x(), 11.0f, 0.25f);
}

// The height above the ground comes from the trajectory's first cloud, whichever keyframe's: a
// drone flying up a metre a keyframe over flat ground puts the ground at one height in its
// odometry frame, from keyframe 0's cloud as from keyframe 5's.
TEST(CloudAfterKeyframe, TheHeightAboveGroundFromALaterKeyframesCloudPutsTheGroundWhereKeyframe0sDoes) {
  std::mt19937 rng(2);
  std::normal_distribution<float> noise(0.0f, 0.002f);
  constexpr double kGround = -0.5;  // the ground's height in the odometry frame
  const auto add_robot = [](TrajectoryBook& book) -> Trajectory& {
    Trajectory& t = book.open(0, 1);
    for (std::uint32_t i = 0; i < 8; ++i) {
      Eigen::Isometry3d odom = Eigen::Isometry3d::Identity();
      odom.linear() = (Eigen::AngleAxisd(0.3 * i, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()))
                          .toRotationMatrix();
      odom.translation() = Eigen::Vector3d(i, 0.0, 1.0 * i);
      t.append(i, i, odom);
    }
    return t;
  };
  // The ground and a post in the body frame of keyframe i, with millimetres of noise.
  const auto cloud_at = [&](const Trajectory& t, std::size_t i) {
    const Eigen::Isometry3d body_T_odom = t.odom[i].inverse();
    geometry::PointCloud cloud;
    for (int x = -15; x <= 15; ++x)
      for (int y = -15; y <= 15; ++y) {
        const Eigen::Vector3d ground = t.odom[i].translation() + Eigen::Vector3d(x, y, 0.0);
        cloud.xyz.push_back((body_T_odom * Eigen::Vector3d(ground.x(), ground.y(), kGround)).cast<float>() +
                            Eigen::Vector3f(noise(rng), noise(rng), noise(rng)));
      }
    for (int z = 0; z < 60; ++z)  // above the ground: the lowest tenth of the points is the ground
      cloud.xyz.push_back((body_T_odom * (t.odom[i].translation() + Eigen::Vector3d(3.0, 0.0, kGround + 0.1 * z)))
                              .cast<float>());
    return cloud;
  };
  const auto ground_of = [](const Trajectory& t) {
    return t.odom[t.height_above_ground->position].translation().z() - t.height_above_ground->metres;
  };
  TrajectoryBook first, later;
  Trajectory& a = add_robot(first);
  Trajectory& b = add_robot(later);
  a.add_cloud(0, cloud_at(a, 0), {1});
  b.add_cloud(5, cloud_at(b, 5), {1});
  b.add_cloud(6, cloud_at(b, 6), {1});  // only the first cloud tells
  ASSERT_TRUE(a.height_above_ground && b.height_above_ground);
  EXPECT_EQ(a.height_above_ground->position, 0u);
  EXPECT_EQ(b.height_above_ground->position, 5u);
  EXPECT_NEAR(a.height_above_ground->metres, 0.5, 0.005);
  EXPECT_NEAR(b.height_above_ground->metres, 5.5, 0.005);
  EXPECT_NEAR(ground_of(b), ground_of(a), 0.005);
  EXPECT_NEAR(ground_of(a), kGround, 0.005);
}

}  // namespace
}  // namespace colrio::backend
