#include "colrio/backend/swarm_mapper.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>

#include <Eigen/Eigenvalues>

#include "colrio/backend/frame_alignment.hpp"
#include "colrio/backend/height_levelling.hpp"
#include "colrio/backend/mapper_outputs.hpp"
#include "colrio/backend/world_joining.hpp"
#include "colrio/codec/cloud_codec.hpp"
#include "colrio/geometry/pose_covariance.hpp"
#include "colrio/geometry/so3.hpp"

namespace colrio::backend {

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

Matrix6d diagonal_information(double sigma_rad, double sigma_m) {
  Matrix6d info = Matrix6d::Zero();
  info.diagonal().head<3>().setConstant(1.0 / (sigma_rad * sigma_rad));
  info.diagonal().tail<3>().setConstant(1.0 / (sigma_m * sigma_m));
  return info;
}

BetweenFactor between(const LoopMeasurement& loop) { return {loop.a, loop.b, loop.a_T_b, loop.information}; }

/// The cloud as kept: as the robot coded it, or losslessly when it sent none coded.
std::vector<std::uint8_t> coded(const geometry::PointCloud& cloud, std::vector<std::uint8_t> coded_cloud) {
  if (!coded_cloud.empty()) return coded_cloud;
  codec::EncodeOptions lossless;
  lossless.codec = codec::Codec::kLossless;
  lossless.keep_time = lossless.keep_ring = true;
  return codec::encode_cloud(cloud, lossless);
}

/// `items` without the positions listed in `drop`.
template <typename T>
std::vector<T> without(std::vector<T> items, const std::vector<std::size_t>& drop) {
  std::vector<bool> dropped(items.size(), false);
  for (const std::size_t i : drop) dropped[i] = true;
  std::vector<T> kept;
  for (std::size_t i = 0; i < items.size(); ++i)
    if (!dropped[i]) kept.push_back(std::move(items[i]));
  return kept;
}

}  // namespace

SwarmMapper::SwarmMapper(SwarmMapperConfig config)
    : config_(std::move(config)),
      loops_(config_),
      ranges_(config_),
      calibration_(config_.min_noise_redundancy),
      schedule_(config_.solver, config_.whole_graph_max_poses, config_.whole_graph_merge_after_updates) {
  if (config_.submap_neighbours < 0) throw std::invalid_argument("swarm mapper: submap_neighbours must be >= 0");
  if (!(config_.loop_sigma_m > 0.0) || !(config_.loop_sigma_rad > 0.0) || !(config_.loop_gate_sigma_m > 0.0) ||
      !(config_.loop_gate_sigma_rad > 0.0) || !(config_.range_sigma > 0.0) || !(config_.range_bias_sigma >= 0.0))
    throw std::invalid_argument("swarm mapper: sigmas must be positive (range_bias_sigma may be 0)");
  if (config_.min_loops_to_align == 0) throw std::invalid_argument("swarm mapper: min_loops_to_align must be >= 1");
}

SwarmMapper::~SwarmMapper() = default;

void SwarmMapper::add_keyframe(MapperKeyframe kf) {
  if (!kf.odom_T_body.matrix().allFinite()) throw std::invalid_argument("swarm mapper: keyframe pose is not finite");
  Trajectory& t = book_.open(kf.robot, kf.session);
  if (!t.indices.empty() && kf.index <= t.indices.back())
    throw std::invalid_argument("swarm mapper: robot " + std::to_string(kf.robot) + " keyframe " +
                                std::to_string(kf.index) + " is not after " + std::to_string(t.indices.back()));
  const Key key = make_key(t.id, kf.index);
  if (t.indices.empty()) {
    graph_.insert(key, kf.odom_T_body);
    graph_.fix(key);  // the gauge of this trajectory's component until it is aligned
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
  }
  t.append(kf.index, kf.stamp, kf.odom_T_body);
  if (config_.ranges) ranges_.advance(kf.robot, kf.stamp, counters_);
  const bool with_cloud = !kf.cloud.empty() || !kf.coded_cloud.empty();
  if (with_cloud) t.add_cloud(t.indices.size() - 1, kf.cloud, coded(kf.cloud, std::move(kf.coded_cloud)));
  else ++counters_.keyframes_awaiting_cloud;
  if (config_.loops) {
    // Place recognition waits for the cloud (its lateral augmentations need it, and its
    // descriptor may come with it).
    if (!with_cloud) {
      if (kf.descriptor) descriptors_awaiting_cloud_.emplace(key, std::move(*kf.descriptor));
    } else if (loops_.insert(t, kf.index, kf.stamp, kf.descriptor, kf.cloud)) {
      pending_queries_.push_back(key);
    } else {
      ++counters_.keyframes_without_descriptor;
    }
  }
  ++counters_.keyframes;
  graph_changed_ = true;
}

void SwarmMapper::add_cloud(MapperCloud c) {
  const auto refused = [&](const std::string& why) {
    return std::invalid_argument("swarm mapper: cloud of robot " + std::to_string(c.robot) + " session " +
                                 std::to_string(c.session) + " keyframe " + std::to_string(c.index) + ": " + why);
  };
  Trajectory* t = book_.find(c.robot, c.session);
  if (!t || !t->position.count(c.index)) throw refused("unknown keyframe");
  const std::size_t i = t->position.at(c.index);
  if (t->has_cloud(i)) throw refused("the keyframe has its cloud already");
  if (c.cloud.empty()) throw refused("empty cloud");
  if (t->newest_cloud && i < *t->newest_cloud)
    throw refused("before keyframe " + std::to_string(t->indices[*t->newest_cloud]) +
                  ", the trajectory's newest cloud (clouds come in index order)");
  t->add_cloud(i, c.cloud, coded(c.cloud, std::move(c.coded_cloud)));
  --counters_.keyframes_awaiting_cloud;
  ++counters_.clouds_late;
  if (!config_.loops) return;
  const Key key = t->key_at(i);
  const auto awaiting = descriptors_awaiting_cloud_.find(key);
  std::optional<place::ScanContext> descriptor = std::move(c.descriptor);
  if (awaiting != descriptors_awaiting_cloud_.end()) {
    descriptor = std::move(awaiting->second);
    descriptors_awaiting_cloud_.erase(awaiting);
  }
  if (loops_.insert(*t, c.index, t->stamps[i], descriptor, c.cloud)) pending_queries_.push_back(key);
  else ++counters_.keyframes_without_descriptor;
}

void SwarmMapper::add_range(const MapperRange& range) {
  ++counters_.ranges_received;
  if (config_.ranges) ranges_.receive(range, book_, counters_);
}

void SwarmMapper::add_loop(const MapperLoop& l) {
  const auto a = book_.key_of(l.robot_a, l.session_a, l.index_a), b = book_.key_of(l.robot_b, l.session_b, l.index_b);
  for (const auto& [key, robot, session, index] : {std::make_tuple(a, l.robot_a, l.session_a, l.index_a),
                                                   std::make_tuple(b, l.robot_b, l.session_b, l.index_b)})
    if (!key)
      throw std::invalid_argument("swarm mapper: loop to unknown keyframe " + std::to_string(index) + " of robot " +
                                  std::to_string(robot) + " session " + std::to_string(session));
  if (*a == *b) throw std::invalid_argument("swarm mapper: loop from a keyframe to itself");
  if (!l.a_T_b.matrix().allFinite()) throw std::invalid_argument("swarm mapper: loop pose is not finite");
  const Matrix6d symmetric = 0.5 * (l.covariance + l.covariance.transpose());
  if (!symmetric.allFinite() || Eigen::SelfAdjointEigenSolver<Matrix6d>(symmetric).eigenvalues().minCoeff() <= 0.0)
    throw std::invalid_argument("swarm mapper: loop covariance is not positive definite");
  pending_loops_.push_back(LoopMeasurement{*a, *b, l.a_T_b, loops_.information(symmetric)});
}

void SwarmMapper::accept_loop(const LoopMeasurement& loop, MapperUpdate& update) {
  Trajectory& qt = book_.of(loop.b);
  const Trajectory& ct = book_.of(loop.a);
  const bool intra = qt.id == ct.id;
  if (intra && !loops_.agrees_with_odometry(loop, qt, graph_)) {
    ++counters_.intra_rejected;
    return;
  }
  qt.last_loop_query[ct.id] = index_of_key(loop.b);  // spaces out the next verifications of the pair
  if (!intra && !(qt.aligned && ct.aligned)) {
    waiting_loops_.push_back(loop);
    ++counters_.inter_waiting;
    return;
  }
  if (!intra) level(loop, update);
  calibration_.add_loop(graph_, between(loop), /*known_inlier=*/intra);  // inter-robot: GNC decides
  ++(intra ? counters_.intra_accepted : counters_.inter_accepted);
  ++update.new_loops;
  graph_changed_ = true;
}

MapperUpdate SwarmMapper::update() {
  MapperUpdate update;
  const auto t0 = Clock::now();
  for (auto& t : book_) t->joined_this_update = false;
  ranges_.retry_unsampled(book_);
  for (const Key q : pending_queries_)
    loops_.detect(q, book_, graph_, counters_, [&](const LoopMeasurement& loop) { accept_loop(loop, update); });
  pending_queries_.clear();
  for (const LoopMeasurement& l : pending_loops_) accept_loop(l, update);
  pending_loops_.clear();
  align(update);
  const std::size_t placed = ranges_.place(book_, graph_, counters_);
  update.new_ranges += placed;
  graph_changed_ = graph_changed_ || placed > 0;
  update.loops_ms = ms_since(t0);
  if (graph_changed_) solve(update, poses_moved_);
  return update;
}

void SwarmMapper::align(MapperUpdate& update) {
  const AlignmentContext context{config_, book_, graph_, ranges_.waiting(), loops_, counters_};
  for (bool progress = true; progress;) {
    const std::size_t before = update.newly_aligned.size();
    for (auto& t : book_)
      if (!t->aligned) apply(align_by_loop_set(*t, waiting_loops_, nullptr, context), *t, update);
    // The first trajectory alone in the world, two others agreeing on a frame (the first robot
    // in a straight tunnel whose loop candidates are all degenerate along it, while two others meet
    // at a corner): the world moves to them, to the earlier of the two, rather than leaving both
    // waiting for the lone one.
    const auto aligned = std::count_if(book_.begin(), book_.end(), [](const auto& t) { return t->aligned; });
    if (aligned == 1 && update.newly_aligned.size() == before)
      for (auto& root : book_)
        for (auto& t : book_)
          if (update.newly_aligned.size() == before && !t->aligned && !root->aligned && t != root)
            apply(align_by_loop_set(*t, waiting_loops_, root.get(), context), *t, update);
    if (config_.ranges)
      for (auto& t : book_)
        if (!t->aligned) apply(align_by_ranges(*t, context), *t, update);
    progress = update.newly_aligned.size() > before;
  }
}

bool SwarmMapper::apply(const AlignmentDecision& d, Trajectory& joining, MapperUpdate& update) {
  const bool by_loops = d.strategy == AlignmentStrategy::loop_set;
  if (!d.summary.empty()) (by_loops ? counters_.last_alignment : counters_.last_range_alignment) = d.summary;
  update.alignment_log.insert(update.alignment_log.end(), d.log.begin(), d.log.end());
  counters_.inter_rejected += d.rejected_waiting.size();
  if (d.reason == AlignmentReason::vetoed_by_ranges) ++counters_.alignments_vetoed_by_ranges;
  if (d.accepted() && d.new_root) {
    // The lone trajectory leaves the world (its first pose stays fixed, as any unaligned one's) and
    // new_root's odometry frame becomes the world; the lone one can join it later.
    for (auto& t : book_) {
      t->aligned = false;
      t->height_group = t->id;
    }
    Trajectory& root = book_[d.new_root->id];
    root.aligned = root.joined_this_update = true;
    world_root_ = root.id;
    update.newly_aligned.push_back(root.robot);
    ++counters_.world_moves;
  }
  if (d.accepted()) {
    join_world(joining, d.world_T_odom, config_.gravity_sigma_rad, graph_);
    // Its height was measured against the references of its ranges, or the robot of its first
    // loop: a loop set may reach robots of other height groups, which its other loops then level.
    std::vector<std::size_t> against = d.height_measured_against;
    if (!d.loops.empty()) {
      const LoopMeasurement& first = d.loops.front();
      against.push_back(trajectory_of_key(trajectory_of_key(first.a) == joining.id ? first.b : first.a));
    }
    assign_height_group(joining, against, book_);
    update.newly_aligned.push_back(joining.robot);
    graph_changed_ = poses_moved_ = true;
    for (const LoopMeasurement& loop : d.loops) {
      level(loop, update);
      calibration_.add_loop(graph_, between(loop), /*known_inlier=*/false);
    }
    counters_.inter_accepted += d.loops.size();
    update.new_loops += d.loops.size();
    ++(by_loops ? counters_.alignments
                : d.strategy == AlignmentStrategy::ranges ? counters_.range_alignments : counters_.range_guided_alignments);
  }
  std::vector<std::size_t> taken = d.accepted_waiting;
  taken.insert(taken.end(), d.rejected_waiting.begin(), d.rejected_waiting.end());
  // The other loops that waited for this robot (found before its frame was fixed, by ranges or
  // by another set) now join robots in one frame: GNC decides on them as on any other.
  if (d.accepted())
    for (std::size_t i = 0; i < waiting_loops_.size(); ++i) {
      const LoopMeasurement& loop = waiting_loops_[i];
      if (!book_.of(loop.a).aligned || !book_.of(loop.b).aligned ||
          std::find(taken.begin(), taken.end(), i) != taken.end())
        continue;
      level(loop, update);
      calibration_.add_loop(graph_, between(loop), /*known_inlier=*/false);
      ++counters_.inter_accepted;
      ++update.new_loops;
      taken.push_back(i);
    }
  if (!taken.empty()) {
    waiting_loops_ = without(std::move(waiting_loops_), taken);
    counters_.inter_waiting = waiting_loops_.size();
  }
  return d.accepted();
}

void SwarmMapper::level(const LoopMeasurement& loop, MapperUpdate& update) {
  const auto levelling = level_heights(loop, world_root_, config_, book_, graph_);
  if (!levelling) return;
  update.alignment_log.push_back(levelling->summary);
  if (levelling->shift_m == 0.0) return;
  ++counters_.height_levellings;
  graph_changed_ = poses_moved_ = true;
}

MapperUpdate SwarmMapper::finish() {
  if (config_.ranges) ranges_.flush(counters_);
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

void SwarmMapper::solve(MapperUpdate& update, bool poses_moved) {
  const auto t0 = Clock::now();
  const SolveSchedule::Kind kind = schedule_.solve(graph_, poses_moved);
  counters_.whole_graph_solves += kind != SolveSchedule::Kind::local;
  counters_.marginals_failed = schedule_.marginals_failed();
  // After a whole-graph solve; the new scales take effect in the next solve (the estimate is from
  // this one's residuals).
  if (kind != SolveSchedule::Kind::local && config_.calibrate_noise)
    last_calibration_change_ = calibration_.step(graph_, book_, counters_);
  counters_.gnc_loop_outliers = counters_.gnc_range_outliers = 0;
  for (const auto& [id, e] : graph_.factors())
    if (!e.known_inlier && e.weight == 0.0)
      ++(std::holds_alternative<RangeFactor>(e.factor) ? counters_.gnc_range_outliers : counters_.gnc_loop_outliers);
  update.solved = true;
  update.solve_ms = ms_since(t0);
  ++counters_.solves;
  graph_changed_ = poses_moved_ = false;
}

std::optional<std::pair<std::uint16_t, std::uint32_t>> SwarmMapper::world_root() const {
  if (world_root_ >= book_.size()) return std::nullopt;
  return std::make_pair(book_[world_root_].robot, book_[world_root_].session);
}

Eigen::Isometry3d fit_frame(const std::vector<Eigen::Isometry3d>& a, const std::vector<Eigen::Isometry3d>& b) {
  if (a.empty() || a.size() != b.size())
    throw std::invalid_argument("fit_frame: needs as many poses on each side, at least one");
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < a.size(); ++i) M += b[i].linear() * a[i].linear().transpose();
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = geometry::nearest_rotation(M);
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < a.size(); ++i) t += b[i].translation() - X.linear() * a[i].translation();
  X.translation() = t / static_cast<double>(a.size());
  return X;
}

std::vector<TrajectoryEstimate> SwarmMapper::estimates() const {
  std::vector<TrajectoryEstimate> out;
  for (const auto& t : book_) {
    TrajectoryEstimate e;
    e.robot = t->robot;
    e.session = t->session;
    e.aligned = t->aligned;
    e.indices = t->indices;
    e.stamps = t->stamps;
    for (std::size_t i = 0; i < t->indices.size(); ++i) e.world_T_body.push_back(graph_.pose(t->key_at(i)));
    if (!e.world_T_body.empty()) e.world_T_odom = fit_frame(t->odom, e.world_T_body);
    if (t->aligned) e.newest_covariance = newest_covariance(*t);
    out.push_back(std::move(e));
  }
  return out;
}

std::optional<Matrix6d> SwarmMapper::newest_covariance(const Trajectory& t) const {
  // The solve's marginal of this trajectory's newest keyframe then, found by its key; before a
  // solve saw it, its first keyframe if that is the gauge (known exactly: the first trajectory).
  const auto& marginals = schedule_.marginals();
  const auto it = marginals.lower_bound(make_key(t.id, 0));
  std::size_t from = 0;
  Matrix6d covariance = Matrix6d::Zero();
  if (it != marginals.end() && trajectory_of_key(it->first) == t.id && t.position.count(index_of_key(it->first))) {
    from = t.position_of(it->first);
    covariance = it->second;
  } else if (t.indices.empty() || !graph_.fixed().count(t.key_at(0))) {
    return std::nullopt;
  }
  // Carried along the odometry factors since, with X_i held at the estimate: each step adds its
  // measurement's covariance (the loops and ranges since would shrink it; left out, it errs large).
  for (std::size_t i = from + 1; i < t.indices.size(); ++i) {
    const auto& odometry = std::get<BetweenFactor>(graph_.factor(t.odometry_factors[i - 1]));
    const Eigen::Isometry3d& before = graph_.pose(t.key_at(i - 1));
    const Eigen::Isometry3d& after = graph_.pose(t.key_at(i));
    covariance = geometry::compose_pose_covariance(before, covariance, before.inverse() * after,
                                                   geometry::between_to_relative(after, odometry.information.inverse()));
  }
  return covariance;
}

std::map<std::pair<std::uint16_t, std::uint16_t>, double> SwarmMapper::range_biases() const {
  return ranges_.biases(graph_);
}

void SwarmMapper::write_g2o(const std::string& path) const { write_graph_g2o(path, graph_); }

void SwarmMapper::write_ranges_csv(const std::string& path) const {
  write_range_factors_csv(path, graph_, book_, ranges_.factors());
}

geometry::PointCloud SwarmMapper::merged_map(double voxel) const { return backend::merged_map(graph_, book_, voxel); }

}  // namespace colrio::backend
