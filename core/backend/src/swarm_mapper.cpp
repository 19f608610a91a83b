#include "colrio/backend/swarm_mapper.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <set>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <utility>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "colrio/backend/chi_square.hpp"
#include "colrio/backend/levenberg_marquardt.hpp"
#include "colrio/backend/pcm.hpp"
#include "colrio/backend/variance_components.hpp"
#include "colrio/geometry/so3.hpp"
#include "colrio/io/g2o.hpp"
#include "colrio/lidar/voxel_grid.hpp"

namespace colrio::backend {

namespace {

/// "(a, b, c, d)" with four significant digits, for the alignment log.
std::string vector_text(const Eigen::Vector4d& v) {
  char buffer[96];
  std::snprintf(buffer, sizeof buffer, "(%.4g, %.4g, %.4g, %.4g)", v(0), v(1), v(2), v(3));
  return buffer;
}

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

Key make_key(std::size_t trajectory, std::uint32_t index) { return (static_cast<Key>(trajectory) << 32) | index; }
std::size_t trajectory_of_key(Key key) { return static_cast<std::size_t>(key >> 32); }
std::uint32_t index_of_key(Key key) { return static_cast<std::uint32_t>(key & 0xffffffffu); }

Matrix6d diagonal_information(double sigma_rad, double sigma_m) {
  Matrix6d info = Matrix6d::Zero();
  info.diagonal().head<3>().setConstant(1.0 / (sigma_rad * sigma_rad));
  info.diagonal().tail<3>().setConstant(1.0 / (sigma_m * sigma_m));
  return info;
}

/// Position of the keyframe nearest in time (stamps ascending, not empty).
std::size_t nearest_keyframe(const std::vector<double>& stamps, double stamp) {
  const auto k = std::lower_bound(stamps.begin(), stamps.end(), stamp);
  if (k == stamps.end()) return stamps.size() - 1;
  if (k != stamps.begin() && stamp - *(k - 1) < *k - stamp) return static_cast<std::size_t>(k - stamps.begin()) - 1;
  return static_cast<std::size_t>(k - stamps.begin());
}

double wrap_angle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

/// The body's height above the ground under it, from a keyframe's cloud (body frame) turned
/// upright by the odometry's gravity-aligned rotation: the ground (or floor) is the lowest surface
/// a LiDAR sees, at the cloud's 10th percentile of height; objects and walls lie above it. nullopt
/// for fewer than 100 points.
std::optional<double> height_above_ground(const geometry::PointCloud& cloud, const Eigen::Matrix3d& odom_R_body) {
  std::vector<double> z;
  z.reserve(cloud.size());
  for (const Eigen::Vector3f& p : cloud.xyz) {
    const double up = (odom_R_body * p.cast<double>()).z();
    if (std::isfinite(up)) z.push_back(up);
  }
  if (z.size() < 100) return std::nullopt;
  const auto k = z.begin() + static_cast<std::ptrdiff_t>(z.size() / 10);
  std::nth_element(z.begin(), k, z.end());
  return -*k;
}

/// `information` with the unit direction `a` made unobservable (an offset along it marginalised
/// out), plus (1000 m)^-2 along it so that it stays positive definite, as factors must be.
Matrix6d without_direction(const Matrix6d& information, const Vector6d& a) {
  const Vector6d Ia = information * a;
  const Matrix6d out = information - Ia * Ia.transpose() / a.dot(Ia) + 1e-6 * a * a.transpose();
  return 0.5 * (out + out.transpose());
}

/// (x, y, z, yaw) of a transform whose roll and pitch are (nearly) zero.
Eigen::Vector4d xyz_yaw_of(const Eigen::Isometry3d& T) {
  const Eigen::Matrix3d& R = T.linear();
  return {T.translation().x(), T.translation().y(), T.translation().z(), std::atan2(R(1, 0), R(0, 0))};
}

Eigen::Isometry3d interpolate(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, double w) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(a.linear()).slerp(w, Eigen::Quaterniond(b.linear())).toRotationMatrix();
  T.translation() = (1.0 - w) * a.translation() + w * b.translation();
  return T;
}

}  // namespace

struct SwarmMapper::Trajectory {
  std::size_t id = 0;
  std::uint16_t robot = 0;
  std::uint32_t session = 0;
  bool aligned = false;
  std::vector<std::uint32_t> indices;
  std::vector<double> stamps;
  std::vector<Eigen::Isometry3d> odom;  // odom_T_body as the robot sent it
  std::vector<double> travelled;        // metres along the odometry up to each keyframe
  std::vector<geometry::PointCloud> clouds;
  std::optional<double> height_above_ground;  // of the first keyframe, from its cloud
  std::map<std::uint32_t, std::size_t> position;  // index -> position in the vectors above
  // Body poses by time: each keyframe, and each range this robot measured (SwarmMapperConfig::max_sample_gap_s).
  struct Sample {
    std::size_t position;  // of the keyframe the pose is given from
    Eigen::Isometry3d keyframe_T_body;
  };
  std::map<double, Sample> samples;
  std::vector<FactorId> odometry_factors;  // for calibrate_noise
  double odometry_information_scale = 1.0;  // its product so far

  Key key_at(std::size_t i) const { return make_key(id, indices[i]); }
};

struct SwarmMapper::Loop {
  Key a = 0, b = 0;  // candidate, query
  Eigen::Isometry3d a_T_b = Eigen::Isometry3d::Identity();
  Matrix6d information = Matrix6d::Identity();
};

SwarmMapper::SwarmMapper(SwarmMapperConfig config)
    : config_(std::move(config)),
      places_(place::ScanContextParams{}),
      verifier_(config_.verification),
      solver_(config_.solver) {
  if (config_.submap_neighbours < 0) throw std::invalid_argument("swarm mapper: submap_neighbours must be >= 0");
  if (!(config_.loop_sigma_m > 0.0) || !(config_.loop_sigma_rad > 0.0) || !(config_.loop_gate_sigma_m > 0.0) ||
      !(config_.loop_gate_sigma_rad > 0.0) || !(config_.range_sigma > 0.0) || !(config_.range_bias_sigma >= 0.0))
    throw std::invalid_argument("swarm mapper: sigmas must be positive (range_bias_sigma may be 0)");
  if (config_.min_loops_to_align == 0) throw std::invalid_argument("swarm mapper: min_loops_to_align must be >= 1");
}

SwarmMapper::~SwarmMapper() = default;

SwarmMapper::Trajectory& SwarmMapper::trajectory_of(std::uint16_t robot, std::uint32_t session) {
  const auto it = trajectory_ids_.find({robot, session});
  if (it != trajectory_ids_.end()) return *trajectories_[it->second];
  auto t = std::make_unique<Trajectory>();
  t->id = trajectories_.size();
  t->robot = robot;
  t->session = session;
  t->aligned = t->id == 0;  // the first trajectory's odometry frame is the world frame
  trajectory_ids_[{robot, session}] = t->id;
  trajectories_.push_back(std::move(t));
  return *trajectories_.back();
}

Eigen::Isometry3d SwarmMapper::odom_pose(Key key) const {
  const Trajectory& t = *trajectories_.at(trajectory_of_key(key));
  return t.odom.at(t.position.at(index_of_key(key)));
}

void SwarmMapper::add_keyframe(MapperKeyframe kf) {
  if (!kf.odom_T_body.matrix().allFinite()) throw std::invalid_argument("swarm mapper: keyframe pose is not finite");
  Trajectory& t = trajectory_of(kf.robot, kf.session);
  if (!t.indices.empty() && kf.index <= t.indices.back())
    throw std::invalid_argument("swarm mapper: robot " + std::to_string(kf.robot) + " keyframe " +
                                std::to_string(kf.index) + " is not after " + std::to_string(t.indices.back()));
  const Key key = make_key(t.id, kf.index);
  if (t.indices.empty()) {
    graph_.insert(key, kf.odom_T_body);
    graph_.fix(key);  // the gauge of this trajectory's component until it is aligned
    t.travelled.push_back(0.0);
    t.height_above_ground = height_above_ground(kf.cloud, kf.odom_T_body.linear());
  } else {
    // The new keyframe continues from its predecessor's current estimate, so corrections carry on.
    const Key prev = t.key_at(t.indices.size() - 1);
    const Eigen::Isometry3d prev_T_body = t.odom.back().inverse() * kf.odom_T_body;
    graph_.insert(key, graph_.pose(prev) * prev_T_body);
    Matrix6d information = kf.relative_covariance.inverse();
    information = 0.5 * (information + information.transpose()).eval();
    if (!information.allFinite()) information = diagonal_information(1e-2, 1e-1);
    t.odometry_factors.push_back(graph_.add(
        BetweenFactor{prev, key, prev_T_body, t.odometry_information_scale * information}, /*known_inlier=*/true));
    t.travelled.push_back(t.travelled.back() + prev_T_body.translation().norm());
  }
  t.position[kf.index] = t.indices.size();
  t.samples[kf.stamp] = {t.indices.size(), Eigen::Isometry3d::Identity()};
  t.indices.push_back(kf.index);
  t.stamps.push_back(kf.stamp);
  t.odom.push_back(kf.odom_T_body);

  if (config_.loops) {
    std::vector<place::LateralAugmentation> augmentations;
    if (kf.descriptor) {
      augmentations = place::augment_laterally(kf.cloud, places_.params(), place::default_lateral_offsets());
      pending_queries_.push_back(key);
    } else {
      ++counters_.keyframes_without_descriptor;  // kept aside by the database, listed there
    }
    places_.insert(place::PlaceKeyframe{{static_cast<std::uint32_t>(t.id), kf.index}, kf.stamp, kf.descriptor,
                                        std::move(augmentations)});
  }
  t.clouds.push_back(std::move(kf.cloud));
  ++counters_.keyframes;
  graph_changed_ = true;
}

void SwarmMapper::add_range(const MapperRange& range) {
  ++counters_.ranges_received;
  if (!config_.ranges) return;
  if (!std::isfinite(range.stamp) || !std::isfinite(range.distance) || !range.keyframe_T_body.matrix().allFinite()) {
    ++counters_.ranges_invalid;
    return;
  }
  // The pose sample is good whatever the range's quality.
  if (!sample(range)) unsampled_ranges_.push_back(range);
  if (range.quality >= 0.0f && range.quality < config_.min_quality) {
    ++counters_.ranges_low_quality;
    return;
  }
  if (!(range.distance >= config_.min_range)) {
    ++counters_.ranges_too_short;
    return;
  }
  pending_ranges_.push_back(range);
}

std::optional<SwarmMapper::Loop> SwarmMapper::verify(Key query, Key candidate, const Eigen::Isometry3d& initial,
                                                     bool seeded) {
  const Trajectory& qt = *trajectories_[trajectory_of_key(query)];
  const Trajectory& ct = *trajectories_[trajectory_of_key(candidate)];
  const std::size_t ci = ct.position.at(index_of_key(candidate));

  // The candidate and its neighbours, placed with the current estimate in the candidate's frame.
  const Eigen::Isometry3d candidate_T_world = graph_.pose(candidate).inverse();
  std::vector<SubmapCloud> neighbours;
  const std::size_t n = static_cast<std::size_t>(config_.submap_neighbours);
  for (std::size_t k = ci >= n ? ci - n : 0; k <= std::min(ct.indices.size() - 1, ci + n); ++k)
    if (k != ci) neighbours.push_back({&ct.clouds[k], candidate_T_world * graph_.pose(ct.key_at(k))});
  const LoopSubmap submap = verifier_.build_submap(ct.clouds[ci], neighbours);
  const LoopVerification v = verifier_.verify(qt.clouds[qt.position.at(index_of_key(query))], submap, initial, seeded);
  ++counters_.verified;
  if (!v.accepted()) {
    ++counters_.verification_rejections[to_string(v.decision)];
    return std::nullopt;
  }
  Loop loop{candidate, query, v.candidate_T_query, loop_information(v.covariance)};
  if (seeded && v.translation_ratio < config_.verification.min_translation_ratio) {
    // Weak along the tunnel: whatever the GICP says there is an alias's guess; the ranges decide it.
    Vector6d a = Vector6d::Zero();
    a.tail<3>() = v.weakest_direction;
    loop.information = without_direction(loop.information, a);
  }
  return loop;
}

Matrix6d SwarmMapper::loop_information(const Matrix6d& verifier_covariance) const {
  Matrix6d covariance = verifier_covariance;
  covariance.diagonal().head<3>().array() += config_.loop_sigma_rad * config_.loop_sigma_rad;
  covariance.diagonal().tail<3>().array() += config_.loop_sigma_m * config_.loop_sigma_m;
  const Matrix6d information = covariance.inverse();
  return 0.5 * (information + information.transpose());
}

void SwarmMapper::add_loop_factor(const Loop& loop, bool known_inlier) {
  // GNC weighs the loop with the scaled information in the graph; the intra-robot gate, PCM and
  // the alignment checks keep the stated one with their own tolerances.
  loop_factors_.push_back(graph_.add(
      BetweenFactor{loop.a, loop.b, loop.a_T_b, counters_.loop_information_scale * loop.information}, known_inlier));
}

void SwarmMapper::detect_loops(Key query, MapperUpdate& update) {
  const Trajectory& qt = *trajectories_[trajectory_of_key(query)];
  const auto candidates = places_.query(place::KeyframeKey{static_cast<std::uint32_t>(qt.id), index_of_key(query)},
                                        config_.place);
  for (const place::PlaceCandidate& c : candidates) {
    ++counters_.candidates;
    const Key candidate = make_key(c.key.robot, c.key.index);
    const bool intra = c.key.robot == qt.id;
    const auto pair = std::make_pair(qt.id, static_cast<std::size_t>(c.key.robot));
    const auto last = last_loop_query_.find(pair);
    if (last != last_loop_query_.end() && index_of_key(query) < last->second + config_.loop_spacing) {
      ++counters_.skipped_near_loop;
      continue;
    }
    // The descriptor's start: its yaw and lateral offset (LoopVerifier::verify).
    Eigen::Isometry3d initial = Eigen::Isometry3d::Identity();
    initial.linear() = Eigen::AngleAxisd(c.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    initial.translation() = Eigen::Vector3d(0.0, c.lateral_offset, 0.0);
    const std::optional<Loop> loop = verify(query, candidate, initial);
    if (!loop) {
      ++(intra ? counters_.intra_rejected : counters_.inter_rejected);
      continue;
    }
    accept_loop(*loop, update);
  }
}

void SwarmMapper::accept_loop(const Loop& loop, MapperUpdate& update) {
  const Trajectory& qt = *trajectories_[trajectory_of_key(loop.b)];
  const Trajectory& ct = *trajectories_[trajectory_of_key(loop.a)];
  const auto pair = std::make_pair(qt.id, ct.id);
  if (qt.id == ct.id) {
    // Against the odometry between the two ends: the gate's tolerance plus the drift that the
    // distance travelled in between allows.
    const double chi2_gate = chi_square_quantile(config_.pcm_probability, 6);
    const std::size_t ia = qt.position.at(index_of_key(loop.a)), ib = qt.position.at(index_of_key(loop.b));
    const double d = std::abs(qt.travelled[ib] - qt.travelled[ia]);
    const double st = std::hypot(config_.loop_gate_sigma_m, config_.drift_per_metre * d);
    const double sr = std::hypot(config_.loop_gate_sigma_rad, 0.1 * config_.drift_per_metre * d);
    const Vector6d e = geometry::se3_log((graph_.pose(loop.a).inverse() * graph_.pose(loop.b)).inverse() * loop.a_T_b);
    const double m2 = e.head<3>().squaredNorm() / (sr * sr) + e.tail<3>().squaredNorm() / (st * st);
    if (m2 > chi2_gate) {
      ++counters_.intra_rejected;
      return;
    }
    add_loop_factor(loop, /*known_inlier=*/true);
    last_loop_query_[pair] = index_of_key(loop.b);
    ++counters_.intra_accepted;
    ++update.new_loops;
    graph_changed_ = true;
    return;
  }
  last_loop_query_[pair] = index_of_key(loop.b);
  if (qt.aligned && ct.aligned) {
    add_loop_factor(loop, /*known_inlier=*/false);  // GNC decides
    ++counters_.inter_accepted;
    ++update.new_loops;
    graph_changed_ = true;
  } else {
    waiting_loops_.push_back(std::make_unique<Loop>(loop));
    ++counters_.inter_waiting;
  }
}

void SwarmMapper::add_loop(const MapperLoop& l) {
  auto key_of = [&](std::uint16_t robot, std::uint32_t session, std::uint32_t index) {
    const auto it = trajectory_ids_.find({robot, session});
    if (it == trajectory_ids_.end() || !trajectories_[it->second]->position.count(index))
      throw std::invalid_argument("swarm mapper: loop to unknown keyframe " + std::to_string(index) + " of robot " +
                                  std::to_string(robot) + " session " + std::to_string(session));
    return make_key(it->second, index);
  };
  const Key a = key_of(l.robot_a, l.session_a, l.index_a), b = key_of(l.robot_b, l.session_b, l.index_b);
  if (a == b) throw std::invalid_argument("swarm mapper: loop from a keyframe to itself");
  if (!l.a_T_b.matrix().allFinite()) throw std::invalid_argument("swarm mapper: loop pose is not finite");
  const Matrix6d symmetric = 0.5 * (l.covariance + l.covariance.transpose());
  if (!symmetric.allFinite() || Eigen::SelfAdjointEigenSolver<Matrix6d>(symmetric).eigenvalues().minCoeff() <= 0.0)
    throw std::invalid_argument("swarm mapper: loop covariance is not positive definite");
  pending_loops_.push_back(Loop{a, b, l.a_T_b, loop_information(symmetric)});
}

void SwarmMapper::try_align(Trajectory& joining, MapperUpdate& update, Trajectory* new_root) {
  // Loops between `joining` and aligned trajectories, each giving world_T_odom of `joining`.
  struct Hypothesis {
    std::size_t loop;
    Eigen::Isometry3d world_T_odom;
    double along_joining, along_other;  // metres travelled at the two ends (for the drift)
    std::size_t other;
    Eigen::Vector2d joining_axis;  // horizontal direction of travel at the joining end (zero if none)
  };
  // Over the keyframes either side (1 m apart); at a turn on the spot there is no direction.
  const auto travel_axis = [&joining](std::size_t p) -> Eigen::Vector2d {
    const std::size_t before = p > 0 ? p - 1 : p, after = std::min(p + 1, joining.odom.size() - 1);
    const Eigen::Vector2d d = (joining.odom[after].translation() - joining.odom[before].translation()).head<2>();
    return d.norm() < 1.0 ? Eigen::Vector2d::Zero() : Eigen::Vector2d(d.normalized());
  };
  std::vector<Hypothesis> hyps;
  for (std::size_t i = 0; i < waiting_loops_.size(); ++i) {
    const Loop& l = *waiting_loops_[i];
    const std::size_t ta = trajectory_of_key(l.a), tb = trajectory_of_key(l.b);
    if (ta != joining.id && tb != joining.id) continue;
    const bool joining_is_b = tb == joining.id;
    const Trajectory& other = *trajectories_[joining_is_b ? ta : tb];
    if (new_root ? &other != new_root : !other.aligned) continue;
    // world_T_odom = X_other * other_T_joining * odom_joining^-1.
    const Key ko = joining_is_b ? l.a : l.b, kj = joining_is_b ? l.b : l.a;
    const Eigen::Isometry3d other_T_joining = joining_is_b ? l.a_T_b : l.a_T_b.inverse();
    hyps.push_back({i, graph_.pose(ko) * other_T_joining * odom_pose(kj).inverse(),
                    joining.travelled[joining.position.at(index_of_key(kj))],
                    other.travelled[other.position.at(index_of_key(ko))], other.id,
                    travel_axis(joining.position.at(index_of_key(kj)))});
  }
  if (hyps.size() < config_.min_loops_to_align) return;

  // Pairwise consistency (PCM): two loops agree when their frame estimates differ by no more than
  // the loops' noise plus the odometry drift over the distance between them on both trajectories.
  const double gate = chi_square_quantile(config_.pcm_probability, 6);
  std::vector<std::vector<std::size_t>> adjacency(hyps.size());
  for (std::size_t i = 0; i < hyps.size(); ++i) {
    for (std::size_t j = i + 1; j < hyps.size(); ++j) {
      const double d = std::abs(hyps[i].along_joining - hyps[j].along_joining) +
                       (hyps[i].other == hyps[j].other ? std::abs(hyps[i].along_other - hyps[j].along_other) : 0.0);
      const double st = std::hypot(std::sqrt(2.0) * config_.loop_gate_sigma_m, config_.drift_per_metre * d);
      const double sr = std::hypot(std::sqrt(2.0) * config_.loop_gate_sigma_rad, 0.1 * config_.drift_per_metre * d);
      const Vector6d e = geometry::se3_log(hyps[i].world_T_odom.inverse() * hyps[j].world_T_odom);
      const double m2 = e.head<3>().squaredNorm() / (sr * sr) + e.tail<3>().squaredNorm() / (st * st);
      if (m2 < gate) {
        adjacency[i].push_back(j);
        adjacency[j].push_back(i);
      }
    }
  }
  const std::vector<std::size_t> clique = maximum_clique(adjacency, hyps.size() <= 64);
  if (clique.size() < config_.min_loops_to_align) return;
  // Loops along one straight stretch cannot tell a place from its repetition further along (a
  // tunnel, a corridor): all of them shift alike along its axis. Where the path turns between
  // them, one shift would have to lie along two axes, and PCM splits such a set. A set on one
  // straight stretch waits until the path turns or the UWB ranges confirm it.
  double turn = 0.0;  // the largest angle between the axes of travel at the loops
  for (std::size_t i = 0; i < clique.size(); ++i)
    for (std::size_t j = i + 1; j < clique.size(); ++j) {
      const Eigen::Vector2d &u = hyps[clique[i]].joining_axis, &v = hyps[clique[j]].joining_axis;
      if (!u.isZero() && !v.isZero()) turn = std::max(turn, std::acos(std::min(1.0, std::abs(u.dot(v)))));
    }
  const bool along_one_stretch = turn < config_.min_loop_turn_rad;
  if (along_one_stretch && !config_.ranges) return;  // waits for a turn

  // The frame: mean of the consistent estimates in the tangent space of the first.
  const Eigen::Isometry3d T0 = hyps[clique.front()].world_T_odom;
  Vector6d mean = Vector6d::Zero();
  for (const std::size_t c : clique) mean += geometry::se3_log(T0.inverse() * hyps[c].world_T_odom);
  const Eigen::Isometry3d world_T_odom = T0 * geometry::se3_exp(mean / static_cast<double>(clique.size()));

  // Repeated structure (a straight tunnel looks the same everywhere) gives sets of false loops
  // that agree with each other; the UWB ranges to the aligned robots are independent evidence.
  std::vector<double> clique_along;
  for (const std::size_t c : clique) clique_along.push_back(hyps[c].along_joining);
  const RangeCheck check = config_.ranges ? check_ranges(joining, world_T_odom, clique_along, new_root) : RangeCheck{};
  if (along_one_stretch && !check.confirms(config_.min_ranges_to_veto)) return;  // waits for a turn or ranges
  counters_.last_alignment = "robot " + std::to_string(joining.robot) + ": " + std::to_string(clique.size()) +
                             " consistent loops with robot " + std::to_string(trajectories_[hyps[clique.front()].other]->robot) +
                             ", " + std::to_string(check.disagree) + " of " + std::to_string(check.used) +
                             " ranges disagree (median |residual| " + std::to_string(check.median_residual) + " m)";
  if (!check.agrees(config_.min_ranges_to_veto)) {
    counters_.last_alignment += ": refused";
    update.alignment_log.push_back("loop alignment " + counters_.last_alignment);
    std::vector<std::unique_ptr<Loop>> keep;
    std::vector<bool> in_clique(waiting_loops_.size(), false);
    for (const std::size_t c : clique) in_clique[hyps[c].loop] = true;
    for (std::size_t i = 0; i < waiting_loops_.size(); ++i) {
      if (in_clique[i]) ++counters_.inter_rejected;
      else keep.push_back(std::move(waiting_loops_[i]));
    }
    counters_.inter_waiting = keep.size();
    waiting_loops_ = std::move(keep);
    ++counters_.alignments_vetoed_by_ranges;
    return;
  }
  counters_.last_alignment += ": accepted";
  if (new_root) {
    // The lone trajectory leaves the world (its first pose stays fixed, as any unaligned one's) and
    // new_root's odometry frame becomes the world; the lone one can join it later.
    for (auto& t : trajectories_) t->aligned = false;
    new_root->aligned = true;
    update.newly_aligned.push_back(new_root->robot);
    counters_.last_alignment += ", the world moves to robot " + std::to_string(new_root->robot);
    ++counters_.world_moves;
  }
  update.alignment_log.push_back("loop alignment " + counters_.last_alignment);
  join_world(joining, world_T_odom, update);
  std::vector<bool> used(waiting_loops_.size(), false);
  for (const std::size_t c : clique) {
    const Loop& l = *waiting_loops_[hyps[c].loop];
    add_loop_factor(l, /*known_inlier=*/false);
    used[hyps[c].loop] = true;
    ++counters_.inter_accepted;
    ++update.new_loops;
  }
  // The joining robot's other loops with aligned robots were inconsistent with the set: rejected.
  std::vector<std::unique_ptr<Loop>> keep;
  std::vector<bool> involved(waiting_loops_.size(), false);
  for (const Hypothesis& h : hyps) involved[h.loop] = true;
  for (std::size_t i = 0; i < waiting_loops_.size(); ++i) {
    if (used[i]) continue;
    if (involved[i]) ++counters_.inter_rejected;
    else keep.push_back(std::move(waiting_loops_[i]));
  }
  counters_.inter_waiting = keep.size();
  waiting_loops_ = std::move(keep);
  ++counters_.alignments;
}

Eigen::Vector3d SwarmMapper::antenna(std::uint16_t robot) const {
  const auto it = config_.antennas.find(robot);
  return it != config_.antennas.end() ? it->second : Eigen::Vector3d::Zero();
}

bool SwarmMapper::sample(const MapperRange& range) {
  const auto it = trajectory_ids_.find({range.robot, range.session});
  if (it == trajectory_ids_.end()) return false;
  Trajectory& t = *trajectories_[it->second];
  const auto k = t.position.find(range.keyframe_index);
  if (k == t.position.end()) return false;
  t.samples.emplace(range.stamp, Trajectory::Sample{k->second, range.keyframe_T_body});
  return true;
}

std::optional<Eigen::Isometry3d> SwarmMapper::body_at(const Trajectory& t, double stamp, bool world) const {
  const auto pose_of = [&](const Trajectory::Sample& s) {
    return (world ? graph_.pose(t.key_at(s.position)) : t.odom[s.position]) * s.keyframe_T_body;
  };
  const auto hi = t.samples.lower_bound(stamp);
  if (hi == t.samples.end()) return std::nullopt;
  if (hi->first == stamp) return pose_of(hi->second);
  if (hi == t.samples.begin()) return std::nullopt;
  const auto lo = std::prev(hi);
  const double gap = hi->first - lo->first;
  if (gap > config_.max_sample_gap_s) return std::nullopt;
  return interpolate(pose_of(lo->second), pose_of(hi->second), (stamp - lo->first) / gap);
}

SwarmMapper::RangeCheck SwarmMapper::check_ranges(const Trajectory& joining, const Eigen::Isometry3d& world_T_odom,
                                                   const std::vector<double>& along, const Trajectory* reference) const {
  // Each range between `joining` (placed by the proposed frame) and an aligned robot (placed by
  // the graph), both ends from their robots' samples; the tolerance is the range gate plus the
  // joining robot's drift over the distance to the nearest loop of the set.
  RangeCheck check;
  std::vector<double> residuals;
  for (const MapperRange& r : pending_ranges_) {
    const auto it = trajectory_ids_.find({r.robot, r.session});
    if (it == trajectory_ids_.end()) continue;
    const Trajectory* measuring = trajectories_[it->second].get();
    const Trajectory* peer = peer_trajectory(r);
    if (!peer) continue;
    const Trajectory* other = measuring == &joining ? peer : peer == &joining ? measuring : nullptr;
    if (!other || other == &joining || (reference ? other != reference : !other->aligned)) continue;
    const auto Tj = body_at(joining, r.stamp, false), To = body_at(*other, r.stamp, true);
    if (!Tj || !To) continue;
    const std::size_t kj = nearest_keyframe(joining.stamps, r.stamp);
    double d = 1e300;
    for (const double a : along) d = std::min(d, std::abs(joining.travelled[kj] - a));
    const double tolerance = 3.0 * std::sqrt(config_.range_sigma * config_.range_sigma +
                                             config_.range_gate_sigma * config_.range_gate_sigma +
                                             std::pow(config_.drift_per_metre * d, 2));
    residuals.push_back(
        std::abs((world_T_odom * *Tj * antenna(joining.robot) - *To * antenna(other->robot)).norm() - r.distance));
    if (residuals.back() > tolerance) ++check.disagree;
  }
  check.used = residuals.size();
  if (!residuals.empty()) {
    std::nth_element(residuals.begin(), residuals.begin() + residuals.size() / 2, residuals.end());
    check.median_residual = residuals[residuals.size() / 2];
  }
  return check;
}

void SwarmMapper::place_ranges(MapperUpdate& update) {
  const double gate = chi_square_quantile(config_.range_gate_probability, 1);
  std::vector<MapperRange> waiting;
  std::size_t waiting_for_alignment = 0;
  for (const MapperRange& r : pending_ranges_) {
    const auto from_it = trajectory_ids_.find({r.robot, r.session});
    if (from_it == trajectory_ids_.end()) {
      waiting.push_back(r);
      continue;
    }
    const Trajectory& from = *trajectories_[from_it->second];
    const Trajectory* peer = peer_trajectory(r);
    const bool from_known = from.position.count(r.keyframe_index) != 0;
    // The peer's body at the range time comes from its samples (its keyframes and its own ranges,
    // each an offset from a keyframe), not from keyframes alone: a robot that stops (a drone
    // hovering at the end of its flight, a minute without a keyframe) still ranges and is still
    // ranged to.
    const bool peer_sampled = peer && !peer->samples.empty() && peer->samples.rbegin()->first >= r.stamp;
    if (!from_known || !peer_sampled) {
      // Not placeable yet: the keyframes or samples may still be on their way. Ranges older than a
      // minute behind their robot's newest keyframe will never be placed.
      if (!from.stamps.empty() && from.stamps.back() - r.stamp > 60.0) ++counters_.ranges_unplaceable;
      else waiting.push_back(r);
      continue;
    }
    if (!from.aligned || !peer->aligned) {
      waiting.push_back(r);  // for range-only alignment, and placed once both share a frame
      ++waiting_for_alignment;
      continue;
    }
    const std::size_t kb = nearest_keyframe(peer->stamps, r.stamp);
    const auto slot = std::make_tuple(from.id, peer->id, r.keyframe_index, kb);
    if (range_slots_.count(slot)) {
      ++counters_.ranges_thinned;
      continue;
    }
    // Peer body pose at the range time from its samples, as an offset from its nearest keyframe.
    const auto peer_body = body_at(*peer, r.stamp, false);
    if (!peer_body) {
      ++counters_.ranges_unsampled;
      continue;
    }
    const Eigen::Vector3d arm_from = r.keyframe_T_body * antenna(r.robot);
    const Eigen::Vector3d arm_to = (peer->odom[kb].inverse() * *peer_body) * antenna(r.peer);
    RangeFactor f{make_key(from.id, r.keyframe_index), peer->key_at(kb), r.distance,
                  config_.range_sigma * config_.range_sigma, arm_from, arm_to, std::nullopt};
    const auto pair = std::minmax(r.robot, r.peer);
    const auto bias_key = range_bias_keys_.find(pair);
    const double bias = bias_key != range_bias_keys_.end() ? graph_.scalar(bias_key->second) : 0.0;
    const double e = f.error(graph_.pose(f.from), graph_.pose(f.to), bias);
    if (e * e / (f.variance + config_.range_gate_sigma * config_.range_gate_sigma) > gate) {
      ++counters_.ranges_gated;
      continue;
    }
    if (config_.range_bias_sigma > 0.0) {
      if (bias_key == range_bias_keys_.end()) {  // the pair's first range: its bias, with its prior
        const Key key = range_bias_keys_.size();
        range_bias_keys_.emplace(pair, key);
        graph_.add_scalar_with_prior(key, 0.0, config_.range_bias_sigma * config_.range_bias_sigma);
        f.bias = key;
      } else {
        f.bias = bias_key->second;
      }
    }
    range_factors_.push_back(graph_.add(f));
    range_slots_.insert(slot);
    ++counters_.ranges_added;
    ++update.new_ranges;
    graph_changed_ = true;
  }
  if (waiting.size() > config_.max_waiting_ranges) {
    const std::size_t drop = waiting.size() - config_.max_waiting_ranges;
    counters_.ranges_unplaceable += drop;
    waiting.erase(waiting.begin(), waiting.begin() + static_cast<std::ptrdiff_t>(drop));
  }
  pending_ranges_ = std::move(waiting);
  counters_.ranges_waiting = pending_ranges_.size();
  counters_.ranges_waiting_for_alignment = std::min(waiting_for_alignment, pending_ranges_.size());
}

const SwarmMapper::Trajectory* SwarmMapper::peer_trajectory(const MapperRange& r) const {
  // The peer's newest session whose keyframes start at or before the range.
  const Trajectory* peer = nullptr;
  for (const auto& t : trajectories_)
    if (t->robot == r.peer && !t->stamps.empty() && t->stamps.front() <= r.stamp) peer = t.get();
  return peer;
}

bool SwarmMapper::settled(const Trajectory& t, const MapperUpdate& update) const {
  return t.aligned && std::find(update.newly_aligned.begin(), update.newly_aligned.end(), t.robot) ==
                          update.newly_aligned.end();
}

void SwarmMapper::try_align_by_ranges(Trajectory& joining, MapperUpdate& update) {
  // Every range between `joining` and an aligned robot, with both ends' poses at its time: robots
  // seen from different sides fix a frame that each alone leaves ill-conditioned. Only robots
  // aligned before this update are references: one that just joined is where its own alignment
  // put it, not yet solved with its ranges to everyone, and alignments chained through such
  // robots compound their errors (nine drones once joined in one update, the last with a residual
  // rms of 8 m).
  std::vector<PosedRange> ranges;
  std::set<std::uint16_t> references;
  std::set<const Trajectory*> reference_trajectories;
  for (const MapperRange& r : pending_ranges_) {
    const auto it = trajectory_ids_.find({r.robot, r.session});
    if (it == trajectory_ids_.end()) continue;
    const Trajectory* a = trajectories_[it->second].get();  // measuring
    const Trajectory* b = peer_trajectory(r);
    if (!b) continue;
    const Trajectory* reference = a == &joining ? b : b == &joining ? a : nullptr;
    if (!reference || !settled(*reference, update)) continue;
    const auto reference_world = body_at(*reference, r.stamp, true);
    const auto joining_odom = body_at(joining, r.stamp, false);
    if (!reference_world || !joining_odom) continue;  // both ends sampled
    PosedRange p;
    p.range.time = r.stamp;
    p.range.range = r.distance;
    p.range.variance = config_.range_sigma * config_.range_sigma;
    p.range.arm_reference = antenna(reference->robot);
    p.range.arm_peer = antenna(joining.robot);
    p.reference_world = *reference_world;
    p.peer_odom = *joining_odom;
    ranges.push_back(p);
    references.insert(reference->robot);
    reference_trajectories.insert(reference);
  }
  if (ranges.size() < config_.range_alignment.min_ranges) return;
  // Retried when the ranges have grown, or, after range-guided loops that came close (consistent
  // but not yet conditioned), when the joining robot has driven on: the overlap it shares with
  // the others grows with its path, not with the ranges.
  std::size_t& tried = range_alignment_tried_[joining.id];
  const auto guided = guided_retry_at_.find(joining.id);
  const bool drove_on = guided != guided_retry_at_.end() && joining.indices.size() >= guided->second;
  if (tried > 0 && !drove_on &&
      static_cast<double>(ranges.size()) < config_.range_alignment_growth * static_cast<double>(tried))
    return;
  tried = ranges.size();
  guided_retry_at_.erase(joining.id);
  ++counters_.range_alignment_attempts;
  std::sort(ranges.begin(), ranges.end(), [](const PosedRange& x, const PosedRange& y) { return x.range.time < y.range.time; });
  if (ranges.size() > config_.max_alignment_ranges) {
    std::vector<PosedRange> thinned;
    for (std::size_t i = 0; i < config_.max_alignment_ranges; ++i)
      thinned.push_back(ranges[i * ranges.size() / config_.max_alignment_ranges]);
    ranges = std::move(thinned);
  }
  // Robots moving at one height leave the z offset unobservable: then it is taken from the
  // ground, as both robots' LiDARs saw it under their first keyframes (the joining robot's start
  // that far above the references' ground), and loops or later ranges refine it in the graph.
  // Without the heights both starts are taken as level: right for ground robots on flat ground,
  // but drones may start metres apart in height (0.5 to 5.6 m measured), and a drone aligned under that
  // assumption fitted its ranges at a mirrored place (x +26.0 m for a true -27.5 m).
  RangeAlignment a = align_from_ranges(ranges, config_.range_alignment);
  std::string with_z;
  if (!a.accepted) {
    RangeAlignmentOptions planar = config_.range_alignment;
    planar.known_z = start_height_offset(joining, reference_trajectories);
    with_z = "with z " + a.reason + "; z = " + std::to_string(*planar.known_z) + " ";
    a = align_from_ranges(ranges, planar);
  }
  std::string to;
  for (const std::uint16_t r : references) to += (to.empty() ? "" : ", ") + std::to_string(r);
  counters_.last_range_alignment = "robot " + std::to_string(joining.robot) + " to robots " + to + " from " +
                                   std::to_string(a.ranges_used) + " ranges: " + with_z +
                                   (a.accepted ? "accepted" : a.reason) +
                                   " (residual rms " + std::to_string(a.residual_rms_m) + " m, median " +
                                   std::to_string(a.median_residual_sigmas) + " sigma, reduced chi2 " +
                                   std::to_string(a.reduced_chi2) + ", cost gap " + std::to_string(a.cost_gap) + ")";
  update.alignment_log.push_back("range alignment " + counters_.last_range_alignment);
  if (a.accepted) {
    join_world(joining, a.world_T_odom, update);
    ++counters_.range_alignments;
    return;
  }
  // Fitted but weak in some direction or ambiguous: its minima are seeds for loops verified where
  // they put the joining robot. (A start that did not converge is still in its minimum's valley,
  // which is the weak direction.)
  if (a.median_residual_sigmas <= config_.range_alignment.max_median_residual_sigmas &&
      a.ranges_used >= config_.range_alignment.min_ranges)
    align_by_guided_loops(joining, a, update);
}

struct SwarmMapper::GuidedLoops {
  struct Measured {
    Loop loop;
    Eigen::Vector4d p;  // world_T_odom (x, y, z, yaw) the loop implies
    Eigen::Matrix4d covariance;
    double along;  // metres along the joining path at the query
  };
  std::vector<Measured> loops;  // consistent with each other and the seed
  Eigen::Isometry3d world_T_odom = Eigen::Isometry3d::Identity();
  std::string outcome;  // empty: accepted
  std::string log;
  Eigen::Vector4d p = Eigen::Vector4d::Zero();  // the fused frame (x, y, z, yaw) and its information
  Eigen::Matrix4d information = Eigen::Matrix4d::Zero();
  std::size_t near = 0;  // places with a settled keyframe within guided_radius_m
  double nearest = std::numeric_limits<double>::infinity();  // horizontal, over the places tried
  /// The frame of loops that agree with each other but not with the seed, to seed another try.
  std::optional<std::pair<Eigen::Vector4d, Eigen::Matrix4d>> reseed;
};

SwarmMapper::GuidedLoops SwarmMapper::guided_loops(const Trajectory& joining, const Eigen::Vector4d& p_seed,
                                                   const Eigen::Matrix4d& seed_covariance, const MapperUpdate& update) {
  GuidedLoops out;
  // The seed's information over (x, y, z, yaw); an axis whose row of the covariance is zero is
  // uninformed and left to the loops (z when it was fixed, known_z; yaw in a reseed, below).
  const auto information_of = [](const Eigen::Matrix4d& covariance) {
    Eigen::Matrix4d information = Eigen::Matrix4d::Zero();
    std::vector<int> active;
    for (int i = 0; i < 4; ++i)
      if (covariance(i, i) > 0.0) active.push_back(i);
    Eigen::MatrixXd c(active.size(), active.size());
    for (std::size_t i = 0; i < active.size(); ++i)
      for (std::size_t j = 0; j < active.size(); ++j) c(i, j) = covariance(active[i], active[j]);
    const Eigen::MatrixXd info = c.inverse();
    for (std::size_t i = 0; i < active.size(); ++i)
      for (std::size_t j = 0; j < active.size(); ++j) information(active[i], active[j]) = info(i, j);
    return information;
  };
  const Eigen::Matrix4d seed_information = information_of(seed_covariance);
  const Eigen::Isometry3d seed_T = planar_yaw_transform(p_seed);
  const double gate = chi_square_quantile(config_.pcm_probability, 4);

  // Query keyframes evenly along the joining path, each with the nearest settled keyframe (in
  // the seed's frame) within reach of the verifier's coarse stage.
  const double path = joining.travelled.back();
  const std::size_t n = config_.guided_verifications;
  std::size_t tried = 0, verified = 0;
  double beyond_reach = std::numeric_limits<double>::infinity();  // smallest squared distance of a loop refused by it
  Eigen::Vector4d beyond_offset = Eigen::Vector4d::Zero(), beyond_sigma = Eigen::Vector4d::Zero();  // of that loop
  std::vector<GuidedLoops::Measured> beyond;  // the loops refused by it
  std::size_t& near = out.near;
  double& nearest = out.nearest;
  for (std::size_t k = 0, i = 0; k < n && i < joining.indices.size(); ++k) {
    const double target = path * (static_cast<double>(k) + 0.5) / static_cast<double>(n);
    while (i + 1 < joining.indices.size() && joining.travelled[i] < target) ++i;
    const Eigen::Isometry3d world_T_query = seed_T * joining.odom[i];
    Key best = 0;
    double best_d = std::numeric_limits<double>::infinity();
    for (const auto& t : trajectories_) {
      if (t.get() == &joining || !settled(*t, update)) continue;
      for (std::size_t c = 0; c < t->indices.size(); ++c) {
        const double d = (graph_.pose(t->key_at(c)).translation() - world_T_query.translation()).head<2>().norm();
        if (d < best_d) {
          best_d = d;
          best = t->key_at(c);
        }
      }
    }
    ++tried;
    nearest = std::min(nearest, best_d);
    if (best_d >= config_.guided_radius_m) continue;
    ++near;
    const std::optional<Loop> loop =
        verify(joining.key_at(i), best, graph_.pose(best).inverse() * world_T_query, /*seeded=*/true);
    if (!loop) continue;
    ++verified;
    // The frame the loop implies, and its covariance from the loop's (numerically: the loop
    // perturbed as BetweenFactor's error is, a_T_b * (Exp(d_rot), d_trans)).
    auto implied = [&](const Eigen::Isometry3d& a_T_b) {
      return xyz_yaw_of(graph_.pose(best) * a_T_b * joining.odom[i].inverse());
    };
    const Eigen::Vector4d p = implied(loop->a_T_b);
    Eigen::Matrix<double, 4, 6> J;
    for (int j = 0; j < 6; ++j) {
      Vector6d d = Vector6d::Zero();
      d(j) = 1e-6;
      Eigen::Vector4d dp = implied(loop->a_T_b * geometry::make_pose(geometry::so3_exp(d.head<3>()), d.tail<3>())) - p;
      dp(3) = wrap_angle(dp(3));
      J.col(j) = dp / 1e-6;
    }
    // The gate's tolerance on top (as for PCM): the candidate's pose estimate has its own error.
    Eigen::Matrix4d cov = J * loop->information.inverse() * J.transpose();
    cov.diagonal().head<3>().array() += config_.loop_gate_sigma_m * config_.loop_gate_sigma_m;
    cov(3, 3) += config_.loop_gate_sigma_rad * config_.loop_gate_sigma_rad;
    Eigen::Vector4d d = p - p_seed;
    d(3) = wrap_angle(d(3));
    // Within the seed's reach: an alias along a repeated structure (a tunnel segment away, a
    // half turn) is many sigma off in the ranges' strong directions.
    const double reach_m2 = d.dot((seed_covariance + cov).ldlt().solve(d));
    if (reach_m2 > gate) {
      if (reach_m2 < beyond_reach) {
        beyond_reach = reach_m2;
        beyond_offset = d;
        beyond_sigma = (seed_covariance + cov).diagonal().cwiseMax(0.0).cwiseSqrt();
      }
      beyond.push_back({*loop, p_seed + d, cov, joining.travelled[i]});
      continue;
    }
    out.loops.push_back({*loop, p_seed + d, cov, joining.travelled[i]});
  }

  // Fuse the seed and the loops into a frame and its information; drop the loop that disagrees
  // most until all agree.
  const auto fuse = [&](std::vector<GuidedLoops::Measured>& loops, const Eigen::Matrix4d& prior) {
    Eigen::Vector4d p;
    Eigen::Matrix4d information;
    for (bool agree = false; !agree;) {
      information = prior;
      Eigen::Vector4d b = prior * p_seed;
      for (const auto& m : loops) {
        const Eigen::Matrix4d I = m.covariance.inverse();
        information += I;
        b += I * m.p;
      }
      p = information.ldlt().solve(b);
      std::size_t worst = loops.size();
      double worst_m2 = gate;
      for (std::size_t k = 0; k < loops.size(); ++k) {
        const Eigen::Vector4d d = p - loops[k].p;
        const double m2 = d.dot(loops[k].covariance.ldlt().solve(d));
        if (m2 > worst_m2) {
          worst_m2 = m2;
          worst = k;
        }
      }
      agree = worst == loops.size();
      if (!agree) loops.erase(loops.begin() + static_cast<std::ptrdiff_t>(worst));
    }
    return std::make_pair(p, information);
  };
  const auto [p, information] = fuse(out.loops, seed_information);
  // Loops beyond the seed's reach that agree with each other say the seed is off (in a straight tunnel: a
  // range alignment 3.5 degrees off in yaw at a stated 0.7): their frame seeds another try. The
  // ranges' yaw, which they contradict, is left out of it and of that try, and the seed's
  // covariance keeps the rest, where the loops say nothing (along a tunnel). Not the fused
  // covariance: that try finds the same loops again, and counting them twice once accepted a frame
  // 2 m off along the tunnel. Not the seed's yaw either: fused with it, the frame lay between the
  // two, 2-3 degrees off in two tunnel missions of eight, and the robot joined there (3 m off at
  // the far end of the tunnel; its true loops, later, were GNC outliers against it).
  if (out.loops.size() < config_.min_loops_to_align && beyond.size() >= config_.min_loops_to_align) {
    Eigen::Matrix4d without_yaw = seed_covariance;
    without_yaw.row(3).setZero();
    without_yaw.col(3).setZero();
    const Eigen::Vector4d q = fuse(beyond, information_of(without_yaw)).first;
    if (beyond.size() >= config_.min_loops_to_align) out.reseed.emplace(q, without_yaw);
  }
  const double min_eigenvalue = Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d>(information).eigenvalues()[0];
  out.p = p;
  out.information = information;
  out.world_T_odom = planar_yaw_transform(p);
  std::vector<double> along;
  for (const auto& m : out.loops) along.push_back(m.along);
  const RangeCheck check = check_ranges(joining, out.world_T_odom, along);
  // How well the frame places the joining robot's keyframes: the worst axis of the worst one, at
  // one sigma. The frame's yaw acts through the lever of the whole path (two loops close together
  // leave it weak, and 0.07 rad over a 100 m tunnel are metres), so a bound in mixed units on the
  // frame's own information would not do.
  double worst_sigma = std::numeric_limits<double>::infinity();
  if (Eigen::FullPivLU<Eigen::Matrix4d>(information).isInvertible()) {
    const Eigen::Matrix4d covariance = information.inverse();
    worst_sigma = 0.0;
    const double c = std::cos(p(3)), s = std::sin(p(3));
    for (const Eigen::Isometry3d& odom : joining.odom) {
      const Eigen::Vector3d q = odom.translation();
      Eigen::Matrix<double, 3, 4> J = Eigen::Matrix<double, 3, 4>::Zero();
      J.leftCols<3>().setIdentity();
      J.col(3) << -s * q.x() - c * q.y(), c * q.x() - s * q.y(), 0.0;
      worst_sigma = std::max(worst_sigma, std::sqrt((J * covariance * J.transpose()).diagonal().maxCoeff()));
    }
  }
  const double max_sigma = config_.guided_max_keyframe_sigma_m;
  if (out.loops.size() < config_.min_loops_to_align)
    out.outcome = "too few consistent loops";
  else if (!(min_eigenvalue >= config_.range_alignment.min_information_eigenvalue) || !(worst_sigma <= max_sigma))
    out.outcome = "still ill-conditioned (a keyframe placed to " + std::to_string(worst_sigma) + " m)";
  else if (!check.confirms(config_.min_ranges_to_veto))
    out.outcome = "the ranges do not confirm it";
  out.log = std::to_string(tried) + " places, " + std::to_string(near) + " near a settled keyframe (nearest " +
            std::to_string(nearest) + " m), " + std::to_string(verified) + " verified (closest beyond the seed's reach: " +
            (std::isfinite(beyond_reach) ? std::to_string(beyond_reach) + ", off by x y z yaw " +
                                               vector_text(beyond_offset) + " at sigmas " + vector_text(beyond_sigma)
                                         : std::string("none")) +
            "), " +
            std::to_string(out.loops.size()) + " consistent; smallest information eigenvalue " +
            std::to_string(min_eigenvalue) + "; " + std::to_string(check.disagree) + " of " +
            std::to_string(check.used) + " ranges disagree: " + (out.outcome.empty() ? "accepted" : out.outcome);
  return out;
}

void SwarmMapper::align_by_guided_loops(Trajectory& joining, const RangeAlignment& alignment, MapperUpdate& update) {
  if (!alignment.covariance.allFinite() || joining.indices.empty()) return;  // singular: no seed
  // The best minimum and its rivals (the ones that made it ambiguous) as seeds, each with the
  // best's covariance: the frames their loops fix must agree.
  std::vector<std::pair<Eigen::Vector4d, Eigen::Matrix4d>> seeds{{alignment.xyz_yaw, alignment.covariance}};
  for (const auto& r : alignment.rivals)
    if (r.cost_gap < config_.range_alignment.min_cost_gap) seeds.emplace_back(r.xyz_yaw, alignment.covariance);
  // The frame that the last try's consistent loops gave (not yet conditioned): a better seed than
  // the ranges' weak direction, which wanders from one alignment to the next.
  if (const auto last = guided_last_.find(joining.id); last != guided_last_.end()) seeds.push_back(last->second);
  std::vector<GuidedLoops> accepted;
  std::size_t far = 0;
  bool close = false;  // a seed's loops agreed but did not yet condition the frame
  double nearest = std::numeric_limits<double>::infinity();
  const std::size_t given = seeds.size();  // a reseed (below) is tried once, not reseeded again
  std::vector<std::size_t> reseeded_from;
  for (std::size_t k = 0; k < seeds.size(); ++k) {
    GuidedLoops g = guided_loops(joining, seeds[k].first, seeds[k].second, update);
    if (g.reseed && k < given) {
      seeds.push_back(*g.reseed);
      reseeded_from.push_back(k);
    }
    nearest = std::min(nearest, g.nearest);
    if (g.near == 0) {  // nothing to verify: summarised below
      ++far;
      continue;
    }
    update.alignment_log.push_back(
        "range-guided loops: robot " + std::to_string(joining.robot) +
        (k < given ? ", seed " + std::to_string(k + 1) + " of " + std::to_string(given)
                   : ", the frame of seed " + std::to_string(reseeded_from[k - given] + 1) + "'s loops") +
        ": " + g.log);
    if (g.outcome.rfind("still ill-conditioned", 0) == 0 && Eigen::FullPivLU<Eigen::Matrix4d>(g.information).isInvertible()) {
      close = true;
      guided_last_[joining.id] = {g.p, g.information.inverse()};
    }
    if (g.outcome.empty()) accepted.push_back(std::move(g));
  }
  if (far > 0)
    update.alignment_log.push_back("range-guided loops: robot " + std::to_string(joining.robot) + ": " +
                                   std::to_string(far) + " of " + std::to_string(seeds.size()) +
                                   " seeds put it near no settled keyframe (nearest " + std::to_string(nearest) + " m)");
  if (accepted.empty()) {
    if (close) guided_retry_at_[joining.id] = joining.indices.size() + config_.guided_retry_keyframes;
    return;
  }
  // Seeds a few decimetres apart (distinct under the ranges' weak information) lead to the same
  // loops and the same frame: one answer. Frames that disagree are an ambiguity the loops did not
  // resolve yet: tried again as the robot drives on. The loops' information is optimistic
  // (independent points), so the comparison has the loop gate's tolerance on top: in a tunnel two
  // seeds once gave frames 6 cm and 0.9 degrees apart, 6 sigma of the loops alone, where an alias
  // is a 12 m segment away.
  const auto best = std::max_element(accepted.begin(), accepted.end(), [](const GuidedLoops& a, const GuidedLoops& b) {
    return a.loops.size() < b.loops.size();
  });
  const double gate = chi_square_quantile(config_.pcm_probability, 4);
  const double tolerance_m = config_.loop_gate_sigma_m * config_.loop_gate_sigma_m;
  const double tolerance_rad = config_.loop_gate_sigma_rad * config_.loop_gate_sigma_rad;
  for (const GuidedLoops& g : accepted) {
    Eigen::Vector4d d = g.p - best->p;
    d(3) = wrap_angle(d(3));
    Eigen::Matrix4d both = Eigen::Matrix4d(g.information.inverse()) + Eigen::Matrix4d(best->information.inverse());
    both.diagonal() += Eigen::Vector4d(tolerance_m, tolerance_m, tolerance_m, tolerance_rad);
    if (d.dot(both.ldlt().solve(d)) > gate) {
      update.alignment_log.push_back("range-guided loops: robot " + std::to_string(joining.robot) +
                                     ": seeds fit with different frames, none taken");
      guided_retry_at_[joining.id] = joining.indices.size() + config_.guided_retry_keyframes;  // more loops may tell
      return;
    }
  }
  join_world(joining, best->world_T_odom, update);
  for (const auto& m : best->loops) {
    add_loop_factor(m.loop, /*known_inlier=*/false);
    ++counters_.inter_accepted;
    ++update.new_loops;
  }
  ++counters_.range_guided_alignments;
}

double SwarmMapper::start_height_offset(const Trajectory& joining, const std::set<const Trajectory*>& references) const {
  // The ground under each reference's start in the world (its first keyframe's estimate less its
  // height above ground), averaged: the joining robot's start is its own height above that.
  double ground = 0.0;
  std::size_t n = 0;
  for (const Trajectory* r : references)
    if (r->height_above_ground) {
      ground += graph_.pose(r->key_at(0)).translation().z() - *r->height_above_ground;
      ++n;
    }
  if (n == 0 || !joining.height_above_ground) return 0.0;
  return ground / static_cast<double>(n) + *joining.height_above_ground - joining.odom[0].translation().z();
}

void SwarmMapper::join_world(Trajectory& joining, const Eigen::Isometry3d& world_T_odom, MapperUpdate& update) {
  for (std::size_t i = 0; i < joining.indices.size(); ++i) {
    const Key k = joining.key_at(i);
    graph_.set_pose(k, world_T_odom * graph_.pose(k));
  }
  const Key first = joining.key_at(0);
  graph_.unfix(first);
  // Gravity prior: the first keyframe's rotation as its odometry gives it (roll and pitch), turned
  // by the yaw of world_T_odom. Information w on the two axes across the world's vertical, next
  // to nothing on the vertical itself and on the position (positive definite, as priors must be).
  const Eigen::Matrix3d R = world_T_odom.linear();
  const Eigen::Matrix3d yaw = Eigen::AngleAxisd(std::atan2(R(1, 0), R(0, 0)), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  PriorFactor gravity;
  gravity.key = first;
  gravity.measured.linear() = yaw * joining.odom[0].linear();
  gravity.measured.translation() = graph_.pose(first).translation();
  const Eigen::Vector3d up = gravity.measured.linear().transpose() * Eigen::Vector3d::UnitZ();  // in the body frame
  constexpr double kFree = 1e-6;  // (1000 m or rad)^-2
  const double w = 1.0 / (config_.gravity_sigma_rad * config_.gravity_sigma_rad);
  gravity.information = kFree * Matrix6d::Identity();
  gravity.information.topLeftCorner<3, 3>() = w * (Eigen::Matrix3d::Identity() - up * up.transpose()) + kFree * up * up.transpose();
  graph_.add(gravity, /*known_inlier=*/true);
  joining.aligned = true;
  update.newly_aligned.push_back(joining.robot);
  graph_changed_ = whole_graph_ = true;  // its poses moved: a local solve would not see them
}

MapperUpdate SwarmMapper::update() {
  MapperUpdate update;
  const auto t0 = Clock::now();
  // Ranges that came before their keyframe; a minute behind their robot's newest keyframe, that
  // keyframe is lost.
  std::vector<MapperRange> unsampled;
  for (const MapperRange& r : unsampled_ranges_) {
    if (sample(r)) continue;
    const auto it = trajectory_ids_.find({r.robot, r.session});
    const bool stale = it != trajectory_ids_.end() && !trajectories_[it->second]->stamps.empty() &&
                       trajectories_[it->second]->stamps.back() - r.stamp > 60.0;
    if (!stale && unsampled.size() < config_.max_waiting_ranges) unsampled.push_back(r);
  }
  unsampled_ranges_ = std::move(unsampled);
  for (const Key q : pending_queries_) detect_loops(q, update);
  pending_queries_.clear();
  for (const Loop& l : pending_loops_) accept_loop(l, update);
  pending_loops_.clear();
  for (bool progress = true; progress;) {  // a robot that joins may let another join through it
    const std::size_t before = update.newly_aligned.size();
    for (auto& t : trajectories_)
      if (!t->aligned) try_align(*t, update);
    // The first trajectory alone in the world, two others agreeing on a frame (the first robot
    // in a straight tunnel whose loop candidates are all degenerate along it, while two others meet
    // at a corner): the world moves to them, to the earlier of the two, rather than
    // leaving both waiting for the lone one.
    const auto aligned = std::count_if(trajectories_.begin(), trajectories_.end(), [](const auto& t) { return t->aligned; });
    if (aligned == 1 && update.newly_aligned.size() == before)
      for (auto& root : trajectories_)
        for (auto& t : trajectories_)
          if (update.newly_aligned.size() == before && !t->aligned && !root->aligned && t != root)
            try_align(*t, update, root.get());
    if (config_.ranges)
      for (auto& t : trajectories_)
        if (!t->aligned) try_align_by_ranges(*t, update);
    progress = update.newly_aligned.size() > before;
  }
  place_ranges(update);
  update.loops_ms = ms_since(t0);

  if (graph_changed_) solve(update, whole_graph_);
  return update;
}

MapperUpdate SwarmMapper::finish() {
  MapperUpdate update = this->update();
  const auto t0 = Clock::now();
  solve(update, true);
  // The noise re-estimate converges in a few steps (each solve moves the residuals less); stop
  // once no scale moves by more than 5 %, well inside the estimate's own error.
  constexpr int kCalibrationRounds = 5;
  for (int round = 0; round < kCalibrationRounds && config_.calibrate_noise && last_calibration_change_ > 0.05; ++round)
    solve(update, true);
  update.solve_ms += ms_since(t0);
  return update;
}

void SwarmMapper::solve(MapperUpdate& update, bool whole_graph) {
  const auto t0 = Clock::now();
  // Local updates keep older factors at their weights. While a whole-graph GNC-TLS (every loop and
  // range re-decided against everything else) fits the budget, every update runs one: a range
  // that fitted an estimate still off where it was added is reconsidered as the graph grows (on
  // a three-robot campus mission local-only updates ended at a swarm rmse of 0.31 m, whole-graph
  // ones at 0.13 m). Beyond the budget, updates are local.
  if (last_whole_solve_ms_ <= config_.whole_graph_budget_ms) whole_graph = true;
  if (whole_graph) {
    solver_.solve_all(graph_);
    last_whole_solve_ms_ = ms_since(t0);
    ++counters_.whole_graph_solves;
    // The new scales take effect in the next solve (the estimate is from this one's residuals).
    if (config_.calibrate_noise) last_calibration_change_ = calibrate_noise();
  } else {
    counters_.whole_graph_solves += solver_.update(graph_).whole_graph;
  }
  counters_.gnc_loop_outliers = counters_.gnc_range_outliers = 0;
  for (const auto& [id, e] : graph_.factors())
    if (!e.known_inlier && e.weight == 0.0)
      ++(std::holds_alternative<RangeFactor>(e.factor) ? counters_.gnc_range_outliers : counters_.gnc_loop_outliers);
  update.solved = true;
  update.solve_ms = ms_since(t0);
  ++counters_.solves;
  graph_changed_ = whole_graph_ = false;
}

double SwarmMapper::calibrate_noise() {
  // Classes: the loop closures (0) and each trajectory's odometry (1 + its id). One scale for all
  // the odometry let the robots with the best odometry stiffen that of a robot whose scans hold
  // its motion weakly (a robot along a tunnel's plainest stretch), whose loops then
  // became GNC outliers against it.
  std::unordered_map<FactorId, int> group;
  for (const FactorId id : loop_factors_) group[id] = 0;
  for (const auto& t : trajectories_)
    for (const FactorId id : t->odometry_factors) group[id] = 1 + static_cast<int>(t->id);
  std::vector<VarianceComponent> components;
  try {
    components = estimate_variance_components(
        graph_,
        [&group](FactorId id) {
          const auto it = group.find(id);
          return it == group.end() ? -1 : it->second;
        },
        1 + static_cast<int>(trajectories_.size()));
  } catch (const std::runtime_error&) {  // a singular graph: the scales stay as they are
    ++counters_.noise_calibration_failures;
    return 0.0;
  }
  double change = 0.0;
  for (std::size_t g = 0; g < components.size(); ++g) {
    const VarianceComponent& c = components[g];
    if (c.redundancy < config_.min_noise_redundancy || !(c.chi2 > 0.0)) continue;
    const double scale = 1.0 / c.variance_factor();
    Trajectory* t = g == 0 ? nullptr : trajectories_[g - 1].get();
    (t ? t->odometry_information_scale : counters_.loop_information_scale) *= scale;
    if (t) counters_.odometry_information_scale[t->robot] = t->odometry_information_scale;
    for (const FactorId id : t ? t->odometry_factors : loop_factors_)
      if (graph_.contains_factor(id)) graph_.scale_information(id, scale);
    change = std::max(change, std::abs(scale - 1.0));
  }
  return change;
}

std::vector<TrajectoryEstimate> SwarmMapper::estimates() const {
  std::vector<TrajectoryEstimate> out;
  for (const auto& t : trajectories_) {
    TrajectoryEstimate e;
    e.robot = t->robot;
    e.session = t->session;
    e.aligned = t->aligned;
    e.indices = t->indices;
    e.stamps = t->stamps;
    for (std::size_t i = 0; i < t->indices.size(); ++i) e.world_T_body.push_back(graph_.pose(t->key_at(i)));
    if (!t->indices.empty()) e.world_T_odom = e.world_T_body.back() * t->odom.back().inverse();
    out.push_back(std::move(e));
  }
  return out;
}

void SwarmMapper::write_g2o(const std::string& path) const {
  io::G2oGraph g;
  for (const auto& [key, pose] : graph_.poses()) g.vertices.push_back({key, pose});
  for (const auto& [id, entry] : graph_.factors()) {
    if (entry.weight <= 0.0) continue;  // rejected outliers are not part of the result
    if (const auto* b = std::get_if<BetweenFactor>(&entry.factor))
      g.edges.push_back({b->from, b->to, b->measured, b->information});
    // Range factors and gravity priors have no g2o record (ranges are in ranges.csv).
  }
  g.fixed.assign(graph_.fixed().begin(), graph_.fixed().end());
  io::write_g2o(path, g);
}

std::map<std::pair<std::uint16_t, std::uint16_t>, double> SwarmMapper::range_biases() const {
  std::map<std::pair<std::uint16_t, std::uint16_t>, double> out;
  for (const auto& [pair, key] : range_bias_keys_) out[pair] = graph_.scalar(key);
  return out;
}

void SwarmMapper::write_ranges_csv(const std::string& path) const {
  std::ofstream out(path);
  if (!out) throw std::runtime_error("cannot write '" + path + "'");
  out << "from_robot,from_index,to_robot,to_index,distance,arm_from_x,arm_from_y,arm_from_z,arm_to_x,arm_to_y,arm_to_z,"
         "residual,weight,bias\n";
  for (const FactorId id : range_factors_) {
    const auto& f = std::get<RangeFactor>(graph_.factor(id));
    const double bias = f.bias ? graph_.scalar(*f.bias) : 0.0;
    out << trajectories_[trajectory_of_key(f.from)]->robot << ',' << index_of_key(f.from) << ','
        << trajectories_[trajectory_of_key(f.to)]->robot << ',' << index_of_key(f.to) << ',' << f.range << ','
        << f.arm_from.x() << ',' << f.arm_from.y() << ',' << f.arm_from.z() << ',' << f.arm_to.x() << ','
        << f.arm_to.y() << ',' << f.arm_to.z() << ',' << f.error(graph_.pose(f.from), graph_.pose(f.to), bias) << ','
        << graph_.weight(id) << ',' << bias << '\n';
  }
}

geometry::PointCloud SwarmMapper::merged_map(double voxel) const {
  geometry::PointCloud all;
  for (const auto& t : trajectories_) {
    if (!t->aligned) continue;
    for (std::size_t i = 0; i < t->indices.size(); ++i) {
      const Eigen::Isometry3f T = graph_.pose(t->key_at(i)).cast<float>();
      const geometry::PointCloud& c = t->clouds[i];
      for (const auto& p : c.xyz) all.xyz.push_back(T * p);
      if (c.has_intensity()) all.intensity.insert(all.intensity.end(), c.intensity.begin(), c.intensity.end());
    }
  }
  if (all.intensity.size() != all.xyz.size()) all.intensity.clear();
  return lidar::voxel_downsample(all, voxel);
}

}  // namespace colrio::backend
