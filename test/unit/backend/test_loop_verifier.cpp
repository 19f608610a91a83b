// LoopVerifier on simulated keyframes: ugv3_campus (a true inter-robot revisit, and streets 60 m
// apart), tunnel3 (aliasing along the axis of a tunnel of identical 12 m segments, and Scan
// Context retrieval over a whole robot's run there), archway3 crossings, uav10_rings drone
// revisits across heights, and bad input. Keyframe clouds are rendered
// in memory at the true poses, moved into the body frame and voxelised at 0.25 m as a robot sends
// them; submaps place the candidate's neighbours with their true poses.
#include "colrio/backend/loop_verifier.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <optional>
#include <utility>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "../place/sim_keyframes.hpp"
#include "colrio/backend/swarm_mapper.hpp"
#include "colrio/lidar/voxel_grid.hpp"
#include "colrio/place/alignment.hpp"
#include "colrio/place/place_database.hpp"
#include "colrio/place/scan_context.hpp"
#include "colrio/sim/scenario.hpp"
#include "colrio/sim/simulator.hpp"

namespace colrio::backend {
namespace {

using place::testing::SimKeyframe;

constexpr double kDeg = M_PI / 180.0;

// Keyframes `spacing` metres apart for each (robot, time window), clouds voxelised at 0.25 m,
// together with the full-resolution descriptor (the robot computes it before downsampling).
struct Keyframes {
  std::vector<SimKeyframe> frames;
  std::vector<place::ScanContext> descriptors;
};

struct Window {
  std::size_t robot;
  double begin, end;
};

Keyframes render(const std::string& scenario, const std::vector<Window>& windows, double spacing) {
  const sim::Simulation sim(sim::load_scenario(std::string(COLRIO_SOURCE_DIR) + "/deploy/scenarios/" + scenario));
  Keyframes out;
  const place::ScanContextParams params;
  for (const Window& w : windows) {
    const double end = std::min(w.end, sim.trajectory(w.robot).end_time());
    place::testing::for_each_keyframe(sim, w.robot, w.begin, end, spacing, [&](SimKeyframe&& kf) {
      out.descriptors.push_back(place::ScanContext::from_cloud(kf.cloud, params));
      kf.cloud = lidar::voxel_downsample(kf.cloud, 0.25);
      out.frames.push_back(std::move(kf));
    });
  }
  return out;
}

// ugv3_campus windows read off the scenario (as in test/unit/place/sim_retrieval_test.cpp): ugv0
// drives the street x = 0 south, ugv1 drives it north a little later, ugv2 drives x = 60.
LoopVerifierSettings campus_settings() {
  LoopVerifierSettings s;
  s.sensor_origin = {0.1, 0.0, 0.35};  // ugv3_campus body_T_lidar
  return s;
}
LoopVerifierSettings tunnel_settings() {
  LoopVerifierSettings s;
  s.sensor_origin = {0.0, 0.0, 0.4};  // tunnel3 body_T_lidar
  return s;
}

const Keyframes& campus() {
  static const Keyframes k = render("ugv3_campus.yaml", {{0, 115.0, 165.0}, {1, 130.0, 180.0}, {2, 220.0, 250.0}}, 2.0);
  return k;
}

// tunnel3: crawler0's first 160 s in the east leg (x from 100 west to 12 and back east to 100:
// every place twice, among identical segments), and about a minute of crawler1 (east leg into
// the corner chamber and north) and crawler2 (north leg into the corner and east): they pass the
// corner at about the same time.
const Keyframes& tunnel() {
  static const Keyframes k = render("tunnel3.yaml", {{0, 0.0, 160.0}, {1, 15.0, 70.0}, {2, 10.0, 65.0}}, 2.0);
  return k;
}

Eigen::Vector3d position(const SimKeyframe& k) { return k.world_T_body.translation(); }

// Index of the keyframe of `robot` nearest to `p`, among indices [first, last).
std::size_t nearest(const Keyframes& k, std::uint32_t robot, const Eigen::Vector3d& p, std::size_t first = 0,
                    std::size_t last = std::numeric_limits<std::size_t>::max()) {
  std::size_t best = k.frames.size();
  double best_d = 1e18;
  for (std::size_t i = first; i < std::min(last, k.frames.size()); ++i) {
    if (k.frames[i].robot != robot) continue;
    const double d = (position(k.frames[i]) - p).head<2>().norm();
    if (d < best_d) best_d = d, best = i;
  }
  return best;
}

// The candidate's submap: its cloud and those of up to `radius` keyframes either side (same
// robot, consecutive in `frames`), placed with their true poses.
LoopSubmap submap_around(LoopVerifier& verifier, const Keyframes& k, std::size_t candidate, int radius = 3) {
  std::vector<SubmapCloud> neighbours;
  const SimKeyframe& c = k.frames[candidate];
  for (int d = -radius; d <= radius; ++d) {
    const auto j = static_cast<std::ptrdiff_t>(candidate) + d;
    if (d == 0 || j < 0 || j >= static_cast<std::ptrdiff_t>(k.frames.size())) continue;
    const SimKeyframe& n = k.frames[static_cast<std::size_t>(j)];
    if (n.robot != c.robot) continue;
    neighbours.push_back({&n.cloud, c.world_T_body.inverse() * n.world_T_body});
  }
  return verifier.build_submap(c.cloud, neighbours);
}

Eigen::Isometry3d truth(const SimKeyframe& candidate, const SimKeyframe& query) {
  return candidate.world_T_body.inverse() * query.world_T_body;
}

double translation_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.translation() - b.translation()).norm();
}
double rotation_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle();
}

Eigen::Isometry3d perturbed(const Eigen::Isometry3d& T, const Eigen::Vector3d& dt, double dyaw) {
  Eigen::Isometry3d P = Eigen::Isometry3d::Identity();
  P.linear() = Eigen::AngleAxisd(dyaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  P.translation() = dt;
  return P * T;
}

void print(const char* what, const LoopVerification& v) {
  const std::string reason = v.reason.empty() ? "" : " (" + v.reason + ")";
  std::printf("%s: %s%s, inliers %.3f, free-space conflicts %.3f, fitness %.4f m^2, sigma %.3f m, "
              "translation ratio %.4f, starts %d, passes %d\n",
              what, to_string(v.decision), reason.c_str(), v.inlier_ratio, v.free_space_conflicts, v.fitness,
              v.point_sigma, v.translation_ratio, v.starts_tried, v.iterations);
}

TEST(LoopVerifier, TrueCampusRevisitIsAcceptedFromOneMetreAndTenDegreesOff) {
  const Keyframes& k = campus();
  LoopVerifier verifier(campus_settings());
  // ugv0's keyframe nearest the crossing's north side (x = 0, y = 10), and ugv1's nearest to it.
  const std::size_t c = nearest(k, 0, {0.0, 10.0, 0.0});
  const std::size_t q = nearest(k, 1, position(k.frames[c]));
  ASSERT_LT(c, k.frames.size());
  ASSERT_LT(q, k.frames.size());
  const Eigen::Isometry3d expected = truth(k.frames[c], k.frames[q]);
  ASSERT_LT(expected.translation().norm(), 2.0);
  const LoopSubmap submap = submap_around(verifier, k, c);
  const Eigen::Vector3d offsets[] = {{1, 0, 0}, {0, 1, 0}, {-0.7, 0.7, 0}, {0.6, -0.8, 0}};
  for (const Eigen::Vector3d& offset : offsets) {
    for (double dyaw : {10.0 * kDeg, -10.0 * kDeg}) {
      const LoopVerification v = verifier.verify(k.frames[q].cloud, submap, perturbed(expected, offset, dyaw));
      print("campus revisit", v);
      ASSERT_TRUE(v.accepted()) << v.reason;
      EXPECT_LT(translation_error(v.candidate_T_query, expected), 0.1);
      EXPECT_LT(rotation_error(v.candidate_T_query, expected), 1.0 * kDeg);
      // A well-posed loop: every direction constrained, covariance the inverse of the information.
      EXPECT_GE(v.translation_ratio, verifier.settings().min_translation_ratio);
      EXPECT_TRUE((v.information * v.covariance).isIdentity(1e-6));
      const Eigen::Vector3d sigma_t = v.covariance.diagonal().tail<3>().cwiseSqrt();
      std::printf("  error %.4f m, %.3f deg; translation sigmas %.4f %.4f %.4f m, yaw sigma %.4f deg\n",
                  translation_error(v.candidate_T_query, expected), rotation_error(v.candidate_T_query, expected) / kDeg,
                  sigma_t.x(), sigma_t.y(), sigma_t.z(), std::sqrt(v.covariance(2, 2)) / kDeg);
      EXPECT_LT(sigma_t.maxCoeff(), 0.05) << sigma_t.transpose();
      EXPECT_GT(sigma_t.minCoeff(), 0.0);
    }
  }
  // As on the server: the start is the descriptor's yaw alone (the robots drive the street in
  // opposite directions, so about 180 degrees), with no translation.
  const place::Alignment a = place::align(k.descriptors[q], k.descriptors[c]);
  const LoopVerification v = verifier.verify(k.frames[q].cloud, submap, a.yaw);
  print("campus revisit from descriptor yaw", v);
  ASSERT_TRUE(v.accepted()) << v.reason;
  EXPECT_LT(translation_error(v.candidate_T_query, expected), 0.1);
  EXPECT_LT(rotation_error(v.candidate_T_query, expected), 1.0 * kDeg);
  // A column shift off by half a turn (a street looks alike both ways) is recovered by the
  // half-turn start, which the start ranking puts first.
  const LoopVerification turned = verifier.verify(k.frames[q].cloud, submap, a.yaw + M_PI);
  print("campus revisit from the descriptor yaw + 180 deg", turned);
  ASSERT_TRUE(turned.accepted()) << turned.reason;
  EXPECT_LT(translation_error(turned.candidate_T_query, expected), 0.1);
  EXPECT_LT(rotation_error(turned.candidate_T_query, expected), 1.0 * kDeg);
}

TEST(LoopVerifier, UnrelatedCampusPlacesAreRejected) {
  const Keyframes& k = campus();
  LoopVerifier verifier(campus_settings());
  int tried = 0;
  // ugv2 on the street x = 60 against ugv0 on x = 0: no overlap whatever the descriptor says.
  for (double y : {-10.0, 5.0, 20.0, 35.0}) {
    const std::size_t c = nearest(k, 0, {0.0, y, 0.0});
    const std::size_t q = nearest(k, 2, {60.0, y, 0.0});
    ASSERT_GT((position(k.frames[c]) - position(k.frames[q])).norm(), 50.0);
    const LoopSubmap submap = submap_around(verifier, k, c);
    const place::Alignment a = place::align(k.descriptors[q], k.descriptors[c]);
    for (double yaw : {a.yaw, 0.0, M_PI}) {
      const LoopVerification v = verifier.verify(k.frames[q].cloud, submap, yaw);
      print("unrelated", v);
      EXPECT_FALSE(v.accepted()) << "y = " << y << ", yaw " << yaw;
      EXPECT_FALSE(v.reason.empty());
      ++tried;
    }
  }
  EXPECT_EQ(tried, 12);
}

TEST(LoopVerifier, TunnelAliasingAlongTheAxisIsRejectedAsDegenerate) {
  const Keyframes& k = tunnel();
  LoopVerifier verifier(tunnel_settings());
  // crawler0's first pass goes west from x = 100: candidate at x = 60, query one segment (12 m)
  // further along the axis. The segments are identical, so Scan Context sees the same place.
  const std::size_t c = nearest(k, 0, {60.0, 0.0, 0.0});
  ASSERT_LT(c, k.frames.size());
  const std::size_t q = nearest(k, 0, position(k.frames[c]) - Eigen::Vector3d(12.0, 0.0, 0.0), 0, c + 20);
  ASSERT_LT(q, k.frames.size());
  const double displacement = truth(k.frames[c], k.frames[q]).translation().norm();
  ASSERT_NEAR(displacement, 12.0, 1.0);
  const LoopSubmap submap = submap_around(verifier, k, c);
  const place::Alignment a = place::align(k.descriptors[q], k.descriptors[c]);
  std::printf("tunnel aliasing: descriptor distance %.3f, yaw %.2f deg\n", a.distance, a.yaw / kDeg);
  // Starts: the aliased hypothesis (the query at the candidate's place), shifted along and across
  // the axis, turned; and the true pose itself.
  std::vector<Eigen::Isometry3d> starts;
  Eigen::Isometry3d aliased = Eigen::Isometry3d::Identity();
  aliased.linear() = Eigen::AngleAxisd(a.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  for (double along : {-1.0, 0.0, 1.0, 6.0})
    for (double dyaw : {0.0, 8.0 * kDeg}) starts.push_back(perturbed(aliased, {along, 0.3, 0.0}, dyaw));
  starts.push_back(truth(k.frames[c], k.frames[q]));
  int degenerate = 0;
  for (const Eigen::Isometry3d& start : starts) {
    const LoopVerification v = verifier.verify(k.frames[q].cloud, submap, start);
    print("tunnel aliasing", v);
    EXPECT_FALSE(v.accepted());
    degenerate += v.decision == LoopDecision::Degenerate;
    if (v.decision == LoopDecision::Degenerate) {
      // The weak direction is the tunnel's axis (the candidate's x, the east leg runs along x).
      EXPECT_GT(std::abs(v.weakest_direction.x()), 0.9) << v.weakest_direction.transpose();
    }
  }
  // Every start that lands on the tunnel walls is judged on the geometry, not on the start.
  EXPECT_EQ(degenerate, static_cast<int>(starts.size()));
}

// A true revisit in the straight east leg: crawler0 at x = 60 on its way west and again on its
// way back east. Unseeded it is as degenerate as the aliases. Seeded (the start from UWB ranges,
// here the truth 0.3 m and 2 degrees off across the axis), it is accepted, and the directions it
// does fix are right: the caller takes the axis from the ranges (SwarmMapper's range-guided loops).
TEST(LoopVerifier, SeededTunnelRevisitIsAcceptedAndFixesEverythingButTheAxis) {
  const Keyframes& k = tunnel();
  LoopVerifier verifier(tunnel_settings());
  // The way west passes x = 60 at t = 33 s, the way back at t = 113 s.
  auto first_pass = [&](std::size_t i) { return k.frames[i].stamp < 70.0; };
  std::size_t c = k.frames.size();
  for (std::size_t i = 0; i < k.frames.size(); ++i)
    if (k.frames[i].robot == 0 && first_pass(i) &&
        (c == k.frames.size() || std::abs(position(k.frames[i]).x() - 60.0) < std::abs(position(k.frames[c]).x() - 60.0)))
      c = i;
  ASSERT_LT(c, k.frames.size());
  std::size_t q = k.frames.size();
  for (std::size_t i = 0; i < k.frames.size(); ++i)
    if (k.frames[i].robot == 0 && !first_pass(i) &&
        (q == k.frames.size() || (position(k.frames[i]) - position(k.frames[c])).head<2>().norm() <
                                     (position(k.frames[q]) - position(k.frames[c])).head<2>().norm()))
      q = i;
  ASSERT_LT(q, k.frames.size());
  ASSERT_LT((position(k.frames[q]) - position(k.frames[c])).head<2>().norm(), 1.5);
  const Eigen::Isometry3d T = truth(k.frames[c], k.frames[q]);
  const Eigen::Isometry3d start = perturbed(T, {0.0, 0.3, 0.0}, 2.0 * kDeg);
  const LoopSubmap submap = submap_around(verifier, k, c);

  const LoopVerification unseeded = verifier.verify(k.frames[q].cloud, submap, start);
  print("tunnel revisit, unseeded", unseeded);
  EXPECT_EQ(unseeded.decision, LoopDecision::Degenerate);

  const LoopVerification v = verifier.verify(k.frames[q].cloud, submap, start, /*seeded=*/true);
  print("tunnel revisit, seeded", v);
  ASSERT_TRUE(v.accepted()) << v.reason;
  EXPECT_EQ(v.starts_tried, 1);  // no other yaw: a half turn is an alias in a tunnel of symmetric segments
  EXPECT_LT(v.translation_ratio, tunnel_settings().min_translation_ratio);
  EXPECT_GT(std::abs(v.weakest_direction.x()), 0.9) << v.weakest_direction.transpose();
  // Across the axis and in height, and in rotation, it is as good as any loop.
  const Eigen::Vector3d error = v.candidate_T_query.translation() - T.translation();
  EXPECT_LT(std::abs(error.y()), 0.05) << error.transpose();
  EXPECT_LT(std::abs(error.z()), 0.05) << error.transpose();
  EXPECT_LT(rotation_error(v.candidate_T_query, T), 0.5 * kDeg);
}

// archway3: open ground with a few trees, poles and archways. The ground pins the height far
// better than the sparse objects pin the horizontal position (3-D information ratio 0.05-0.10,
// within the tunnel's range), yet the horizontal position is known to millimetres: a crossing
// of two robots' paths is a loop, and it is the only kind archway3 has.
TEST(LoopVerifier, ArchwayCrossingsAreAcceptedThoughTheGroundOutweighsTheTrees) {
  // rover0 crosses rover1's path near (0, -12) and rover2's near (-34, -10).
  static const Keyframes k = render("archway3.yaml", {{0, 85.0, 150.0}, {1, 110.0, 160.0}, {2, 95.0, 140.0}}, 2.0);
  LoopVerifierSettings settings;
  settings.sensor_origin = {0.0, 0.0, 0.4};  // archway3 body_T_lidar
  LoopVerifier verifier(settings);
  const std::pair<std::uint32_t, Eigen::Vector3d> crossings[] = {{1, {0.0, -12.0, 0.0}}, {2, {-34.0, -10.0, 0.0}}};
  for (const auto& [other, place] : crossings) {
    const std::size_t c = nearest(k, 0, place);
    const std::size_t q = nearest(k, other, position(k.frames[c]));
    ASSERT_LT(c, k.frames.size());
    ASSERT_LT(q, k.frames.size());
    const Eigen::Isometry3d expected = truth(k.frames[c], k.frames[q]);
    ASSERT_LT(expected.translation().norm(), 3.0);
    const LoopSubmap submap = submap_around(verifier, k, c);
    for (double dyaw : {0.0, 8.0 * kDeg}) {
      const LoopVerification v = verifier.verify(k.frames[q].cloud, submap, perturbed(expected, {0.5, 0.3, 0.0}, dyaw));
      print("archway crossing", v);
      ASSERT_TRUE(v.accepted()) << v.reason;
      EXPECT_LT(translation_error(v.candidate_T_query, expected), 0.1);
      EXPECT_LT(rotation_error(v.candidate_T_query, expected), 1.0 * kDeg);
      EXPECT_LT(v.covariance.diagonal().tail<3>().cwiseSqrt().maxCoeff(), 0.05);
    }
  }
}

// uav10_rings: drones 2.5-12 m up see the ground only beyond 10-45 m, where the 16 rings lie
// metres apart, and revisit places at other heights. Keyframes 1 m apart as the odometry makes
// them, submaps of SwarmMapper's size (8 either side). True revisits (within 2 m horizontally,
// another drone or the same one 30 s later), started 0.6 m and 5 degrees off, are mostly
// accepted; starts at zero offset from a keyframe 8-40 m away (what a retrieval that aliases
// would ask) are rejected, or accepted only where GICP found the true pose (drones see far).
TEST(LoopVerifier, DroneRevisitsAcrossHeightsAreAcceptedAndNoWrongPoseIs) {
  static const Keyframes k = render("uav10_rings.yaml", {{0, 0.0, 120.0}, {1, 0.0, 120.0}, {2, 0.0, 120.0}}, 1.0);
  LoopVerifierSettings settings;
  settings.sensor_origin = {0.0, 0.0, 0.12};  // uav10_rings body_T_lidar
  LoopVerifier verifier(settings);
  const int neighbours = SwarmMapperConfig{}.submap_neighbours;
  int revisits = 0, revisits_accepted = 0, far = 0, far_accepted = 0;
  double height_change = 0.0;
  for (std::size_t c = 0; c < k.frames.size(); c += 3) {
    const SimKeyframe& candidate = k.frames[c];
    bool revisit_done = false, far_done = false;
    std::optional<LoopSubmap> submap;
    for (std::size_t q = c + 1; q < k.frames.size() && !(revisit_done && far_done); ++q) {
      const SimKeyframe& query = k.frames[q];
      if (query.robot == candidate.robot && query.stamp - candidate.stamp < 30.0) continue;
      const Eigen::Isometry3d expected = truth(candidate, query);
      const double apart = (position(query) - position(candidate)).head<2>().norm();
      const bool revisit = apart < 2.0 && !revisit_done;
      if (!revisit && !(apart > 8.0 && apart < 40.0 && !far_done && q % 7 == 0)) continue;
      if (!submap) submap = submap_around(verifier, k, c, neighbours);
      Eigen::Isometry3d start = perturbed(expected, {0.5, -0.3, 0.0}, 5.0 * kDeg);
      if (!revisit) start.translation() = Eigen::Vector3d(0.0, 0.0, expected.translation().z());
      const LoopVerification v = verifier.verify(query.cloud, *submap, start);
      const double error = translation_error(v.candidate_T_query, expected);
      if (revisit) {
        revisit_done = true;
        ++revisits;
        revisits_accepted += v.accepted();
        height_change = std::max(height_change, std::abs(expected.translation().z()));
        print("drone revisit", v);
      } else {
        far_done = true;
        ++far;
        far_accepted += v.accepted();
      }
      if (v.accepted()) {
        EXPECT_LT(error, 0.1) << "wrong pose accepted: drone " << query.robot << " keyframe " << query.index
                              << " against drone " << candidate.robot << " keyframe " << candidate.index;
        EXPECT_LT(rotation_error(v.candidate_T_query, expected), 1.0 * kDeg);
      }
    }
  }
  std::printf("uav10 drones 0-2: %d revisits (height changes up to %.1f m), %d accepted; %d starts 8-40 m away, "
              "%d accepted (at the true pose)\n",
              revisits, height_change, revisits_accepted, far, far_accepted);
  ASSERT_GE(revisits, 20);
  ASSERT_GE(far, 50);
  // Measured: 15 of 26 (the rest have too little overlap within 0.5 m); none before the
  // free-space test ignored the other sensor's field-of-view edge (1.4-6.6 % "conflicts").
  EXPECT_GE(revisits_accepted, revisits / 2);
}

TEST(LoopVerifier, NoFalseLoopSurvivesOnTunnel3) {
  // As on the server: keyframes arrive in time order, each is queried against the database of
  // those before it, the top Scan Context candidate is verified, then the keyframe is inserted.
  // Every third keyframe queries (to keep the test short; the database gets them all).
  const Keyframes& k = tunnel();
  LoopVerifier verifier(tunnel_settings());
  place::PlaceDatabase db;
  place::QueryOptions options;
  options.exclude_recent = 15;  // keyframes are 2 m apart here: 30 m
  options.max_candidates = 1;
  std::vector<std::size_t> arrival(k.frames.size());
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::size_t> slot;
  for (std::size_t i = 0; i < k.frames.size(); ++i) {
    arrival[i] = i;
    slot[{k.frames[i].robot, k.frames[i].index}] = i;
  }
  std::stable_sort(arrival.begin(), arrival.end(),
                   [&](std::size_t a, std::size_t b) { return k.frames[a].stamp < k.frames[b].stamp; });
  int candidates = 0, true_candidates = 0, accepted = 0, true_accepted = 0, degenerate = 0;
  std::vector<double> submap_ms, verify_ms;
  for (std::size_t n = 0; n < arrival.size(); ++n) {
    const std::size_t i = arrival[n];
    const SimKeyframe& q = k.frames[i];
    const place::KeyframeKey key{q.robot, q.index};
    std::vector<place::PlaceCandidate> found;
    if (n % 3 == 0) found = db.query(k.descriptors[i], key, q.stamp, options);
    for (const place::PlaceCandidate& pc : found) {
      const std::size_t c = slot.at({pc.key.robot, pc.key.index});
      const Eigen::Isometry3d expected = truth(k.frames[c], q);
      ++candidates;
      true_candidates += expected.translation().norm() < 5.0;
      const auto t0 = std::chrono::steady_clock::now();
      const LoopSubmap submap = submap_around(verifier, k, c, 2);
      const auto t1 = std::chrono::steady_clock::now();
      const LoopVerification v = verifier.verify(q.cloud, submap, pc.yaw, pc.lateral_offset);
      const auto t2 = std::chrono::steady_clock::now();
      submap_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
      verify_ms.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
      degenerate += v.decision == LoopDecision::Degenerate;
      if (!v.accepted()) continue;
      ++accepted;
      const double error = translation_error(v.candidate_T_query, expected);
      true_accepted += error < 0.5;
      EXPECT_LT(error, 0.5) << "false loop accepted: query robot " << q.robot << " at " << position(q).transpose()
                            << ", candidate robot " << k.frames[c].robot << " at " << position(k.frames[c]).transpose();
      print("tunnel3 accepted", v);
    }
    place::PlaceKeyframe p;
    p.key = key;
    p.stamp = q.stamp;
    p.descriptor = k.descriptors[i];
    db.insert(std::move(p));
  }
  const auto median = [](std::vector<double> t) {
    std::sort(t.begin(), t.end());
    return t.empty() ? 0.0 : t[t.size() / 2];
  };
  std::printf("tunnel3: %zu keyframes, %d candidates verified (%d within 5 m of the truth), %d degenerate, "
              "%d accepted (%d true); median per candidate: submap %.1f ms, verification %.1f ms\n",
              k.frames.size(), candidates, true_candidates, degenerate, accepted, true_accepted, median(submap_ms),
              median(verify_ms));
  ASSERT_GT(candidates, 30);
  // Scan Context aliases nearly everywhere here; the verifier lets through only true loops, and
  // those only where the geometry fixes the pose (the corner chamber).
  EXPECT_GT(candidates - true_candidates, candidates / 2);
  EXPECT_EQ(accepted, true_accepted);
  EXPECT_GT(accepted, 0);
}

TEST(LoopVerifier, BadInputIsRejectedOrNamedNeverACrash) {
  const Keyframes& k = campus();
  LoopVerifier verifier(campus_settings());
  const std::size_t c = nearest(k, 0, {0.0, 10.0, 0.0});
  const std::size_t q = nearest(k, 1, position(k.frames[c]));
  const LoopSubmap submap = submap_around(verifier, k, c);
  const geometry::PointCloud empty;

  LoopVerification v = verifier.verify(empty, submap, 0.0);
  EXPECT_EQ(v.decision, LoopDecision::BadInput);
  EXPECT_NE(v.reason.find("query"), std::string::npos) << v.reason;

  const LoopSubmap empty_submap = verifier.build_submap(empty, {});
  v = verifier.verify(k.frames[q].cloud, empty_submap, 0.0);
  EXPECT_EQ(v.decision, LoopDecision::BadInput);
  EXPECT_NE(v.reason.find("submap"), std::string::npos) << v.reason;

  for (double bad : {std::nan(""), std::numeric_limits<double>::infinity()}) {
    v = verifier.verify(k.frames[q].cloud, submap, bad);
    EXPECT_EQ(v.decision, LoopDecision::BadInput);
    EXPECT_NE(v.reason.find("yaw"), std::string::npos) << v.reason;
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.translation().x() = bad;
    EXPECT_EQ(verifier.verify(k.frames[q].cloud, submap, pose).decision, LoopDecision::BadInput);
  }

  // All-NaN query: nothing to align.
  geometry::PointCloud nan_cloud;
  nan_cloud.xyz.assign(5000, Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN()));
  v = verifier.verify(nan_cloud, submap, 0.0);
  EXPECT_EQ(v.decision, LoopDecision::BadInput);

  // NaN points mixed into real clouds (no-return markers) are skipped: the revisit still verifies.
  geometry::PointCloud query = k.frames[q].cloud, candidate = k.frames[c].cloud;
  for (std::size_t i = 0; i < query.size(); i += 10) query.xyz[i].x() = std::numeric_limits<float>::quiet_NaN();
  for (std::size_t i = 0; i < candidate.size(); i += 10) candidate.xyz[i].y() = std::numeric_limits<float>::infinity();
  const LoopSubmap nan_submap = verifier.build_submap(candidate, {});
  EXPECT_GT(nan_submap.dropped_points, 0u);
  v = verifier.verify(query, nan_submap, truth(k.frames[c], k.frames[q]));
  EXPECT_TRUE(v.accepted()) << v.reason;

  // A few points always fit somewhere: refused, not judged.
  geometry::PointCloud tiny;
  tiny.xyz.assign(k.frames[q].cloud.xyz.begin(), k.frames[q].cloud.xyz.begin() + 50);
  EXPECT_EQ(verifier.verify(tiny, submap, 0.0).decision, LoopDecision::BadInput);

  // Inconsistent channels, a null neighbour, a non-finite neighbour pose, bad settings: named errors.
  geometry::PointCloud inconsistent = k.frames[q].cloud;
  inconsistent.intensity.assign(3, 1.0f);
  EXPECT_EQ(verifier.verify(inconsistent, submap, 0.0).decision, LoopDecision::BadInput);
  EXPECT_THROW(verifier.build_submap(k.frames[c].cloud, {SubmapCloud{}}), std::invalid_argument);
  Eigen::Isometry3d nan_pose = Eigen::Isometry3d::Identity();
  nan_pose.translation().y() = std::nan("");
  EXPECT_THROW(verifier.build_submap(k.frames[c].cloud, {SubmapCloud{&k.frames[q].cloud, nan_pose}}),
               std::invalid_argument);
  LoopVerifierSettings bad_settings;
  bad_settings.stages = {0.5, 1.0};
  try {
    LoopVerifier unused(bad_settings);
    ADD_FAILURE() << "increasing stages accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("stages"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace colrio::backend

