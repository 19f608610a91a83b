#include "colrio/backend/loop_closing.hpp"

#include <algorithm>
#include <cmath>

#include "colrio/backend/chi_square.hpp"
#include "colrio/geometry/so3.hpp"

namespace colrio::backend {

namespace {

/// `information` with the unit direction `a` made unobservable (an offset along it marginalised
/// out), plus (1000 m)^-2 along it so that it stays positive definite, as factors must be.
Matrix6d without_direction(const Matrix6d& information, const Vector6d& a) {
  const Vector6d Ia = information * a;
  const Matrix6d out = information - Ia * Ia.transpose() / a.dot(Ia) + 1e-6 * a * a.transpose();
  return 0.5 * (out + out.transpose());
}

}  // namespace

LoopCloser::LoopCloser(const SwarmMapperConfig& config)
    : config_(config), places_(place::ScanContextParams{}), verifier_(config.verification) {}

bool LoopCloser::insert(const Trajectory& t, std::uint32_t index, double stamp,
                        const std::optional<place::ScanContext>& descriptor, const geometry::PointCloud& cloud) {
  std::vector<place::LateralAugmentation> augmentations;
  if (descriptor) augmentations = place::augment_laterally(cloud, places_.params(), place::default_lateral_offsets());
  // A keyframe without a descriptor is kept aside by the database, listed there.
  places_.insert(place::PlaceKeyframe{{static_cast<std::uint32_t>(t.id), index}, stamp, descriptor,
                                      std::move(augmentations)});
  return descriptor.has_value();
}

void LoopCloser::detect(Key query, const TrajectoryBook& book, const PoseGraph& graph, MapperCounters& counters,
                        const std::function<void(const LoopMeasurement&)>& accept) {
  const Trajectory& qt = book.of(query);
  const auto candidates = places_.query(place::KeyframeKey{static_cast<std::uint32_t>(qt.id), index_of_key(query)},
                                        config_.place);
  for (const place::PlaceCandidate& c : candidates) {
    ++counters.candidates;
    const Key candidate = make_key(c.key.robot, c.key.index);
    const auto last = qt.last_loop_query.find(c.key.robot);
    if (last != qt.last_loop_query.end() && index_of_key(query) < last->second + config_.loop_spacing) {
      ++counters.skipped_near_loop;
      continue;
    }
    // The descriptor's start: its yaw and lateral offset (LoopVerifier::verify).
    Eigen::Isometry3d initial = Eigen::Isometry3d::Identity();
    initial.linear() = Eigen::AngleAxisd(c.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    initial.translation() = Eigen::Vector3d(0.0, c.lateral_offset, 0.0);
    const std::optional<LoopMeasurement> loop = verify(query, candidate, initial, false, book, graph, counters);
    if (loop) {
      accept(*loop);
    } else {
      ++(c.key.robot == qt.id ? counters.intra_rejected : counters.inter_rejected);
    }
  }
}

std::optional<LoopMeasurement> LoopCloser::verify(Key query, Key candidate, const Eigen::Isometry3d& initial,
                                                  bool seeded, const TrajectoryBook& book, const PoseGraph& graph,
                                                  MapperCounters& counters) {
  const Trajectory& qt = book.of(query);
  const Trajectory& ct = book.of(candidate);
  const std::size_t qi = qt.position_of(query), ci = ct.position_of(candidate);
  if (!qt.has_cloud(qi) || !ct.has_cloud(ci)) return std::nullopt;

  // The candidate and its neighbours that have their clouds, placed with the current estimate in
  // the candidate's frame.
  const Eigen::Isometry3d candidate_T_world = graph.pose(candidate).inverse();
  const std::size_t n = static_cast<std::size_t>(config_.submap_neighbours);
  const std::size_t first = ci >= n ? ci - n : 0, last = std::min(ct.indices.size() - 1, ci + n);
  const geometry::PointCloud candidate_cloud = ct.cloud(ci);  // the book keeps them coded
  std::vector<geometry::PointCloud> clouds;
  clouds.reserve(last - first);  // no reallocation: the neighbours point into it
  std::vector<SubmapCloud> neighbours;
  for (std::size_t k = first; k <= last; ++k) {
    if (k == ci || !ct.has_cloud(k)) continue;
    clouds.push_back(ct.cloud(k));
    neighbours.push_back({&clouds.back(), candidate_T_world * graph.pose(ct.key_at(k))});
  }
  const LoopSubmap submap = verifier_.build_submap(candidate_cloud, neighbours);
  const LoopVerification v = verifier_.verify(qt.cloud(qi), submap, initial, seeded);
  ++counters.verified;
  if (!v.accepted()) {
    ++counters.verification_rejections[to_string(v.decision)];
    return std::nullopt;
  }
  LoopMeasurement loop{candidate, query, v.candidate_T_query, information(v.covariance)};
  if (seeded && v.translation_ratio < config_.verification.min_translation_ratio) {
    // Weak along one direction (a tunnel's axis): whatever the GICP says there is an alias's guess.
    Vector6d a = Vector6d::Zero();
    a.tail<3>() = v.weakest_direction;
    loop.information = without_direction(loop.information, a);
  }
  return loop;
}

bool LoopCloser::agrees_with_odometry(const LoopMeasurement& loop, const Trajectory& t, const PoseGraph& graph) const {
  const double chi2_gate = chi_square_quantile(config_.pcm_probability, 6);
  const double d = std::abs(t.travelled[t.position_of(loop.b)] - t.travelled[t.position_of(loop.a)]);
  const double st = std::hypot(config_.loop_gate_sigma_m, config_.drift_per_metre * d);
  const double sr = std::hypot(config_.loop_gate_sigma_rad, 0.1 * config_.drift_per_metre * d);
  const Vector6d e = geometry::se3_log((graph.pose(loop.a).inverse() * graph.pose(loop.b)).inverse() * loop.a_T_b);
  return e.head<3>().squaredNorm() / (sr * sr) + e.tail<3>().squaredNorm() / (st * st) <= chi2_gate;
}

Matrix6d LoopCloser::information(const Matrix6d& verifier_covariance) const {
  Matrix6d covariance = verifier_covariance;
  covariance.diagonal().head<3>().array() += config_.loop_sigma_rad * config_.loop_sigma_rad;
  covariance.diagonal().tail<3>().array() += config_.loop_sigma_m * config_.loop_sigma_m;
  const Matrix6d information = covariance.inverse();
  return 0.5 * (information + information.transpose());
}

}  // namespace colrio::backend
