#pragma once
// Loop closing: Scan Context++ candidates for each new keyframe, each verified by GICP against a
// submap around the candidate, and the test of an intra-robot loop against the odometry.
#include <functional>
#include <optional>

#include <Eigen/Geometry>

#include "colrio/backend/loop_verifier.hpp"
#include "colrio/backend/mapper_counters.hpp"
#include "colrio/backend/swarm_mapper_config.hpp"
#include "colrio/backend/trajectory_book.hpp"
#include "colrio/place/place_database.hpp"

namespace colrio::backend {

/// A verified loop closure: candidate keyframe a, query keyframe b, the measured a_T_b and the
/// information the verifier gives it (with the loop sigma floors added).
struct LoopMeasurement {
  Key a = 0, b = 0;
  Eigen::Isometry3d a_T_b = Eigen::Isometry3d::Identity();
  Matrix6d information = Matrix6d::Identity();
};

class LoopCloser {
 public:
  explicit LoopCloser(const SwarmMapperConfig& config);

  /// Enters a keyframe into the place database; true when it carries a descriptor and is queued
  /// for detect(). Call after its trajectory holds it, and its cloud if it has a descriptor: then
  /// it is a candidate, and its query finds the keyframes entered before it. The database's
  /// exclusions (index and time apart) are symmetric, so keyframes may enter in any order.
  bool insert(const Trajectory& t, std::uint32_t index, double stamp, const std::optional<place::ScanContext>& descriptor,
              const geometry::PointCloud& cloud);
  /// The query's place candidates, each not spaced out by a loop just accepted with its trajectory
  /// (SwarmMapperConfig::loop_spacing), verified in turn; every verified loop goes to `accept`,
  /// which may accept it before the next candidate is considered.
  void detect(Key query, const TrajectoryBook& book, const PoseGraph& graph, MapperCounters& counters,
              const std::function<void(const LoopMeasurement&)>& accept);
  /// GICP of the query keyframe against a submap around the candidate (its neighbours without a
  /// cloud left out), from candidate_T_query = `initial`. `seeded` (the start known from
  /// elsewhere, the ranges): LoopVerifier's seeded verification, and a loop weak along one
  /// horizontal direction keeps no information along it. nullopt, uncounted, when the query or
  /// the candidate has no cloud.
  std::optional<LoopMeasurement> verify(Key query, Key candidate, const Eigen::Isometry3d& initial, bool seeded,
                                        const TrajectoryBook& book, const PoseGraph& graph, MapperCounters& counters);
  /// An intra-robot loop against the current estimate between its ends: within the loop gate's
  /// tolerance plus the drift that the distance travelled between them allows.
  bool agrees_with_odometry(const LoopMeasurement& loop, const Trajectory& t, const PoseGraph& graph) const;
  /// The verifier's covariance with the loop sigma floors added, as information.
  Matrix6d information(const Matrix6d& verifier_covariance) const;

 private:
  const SwarmMapperConfig& config_;
  place::PlaceDatabase places_;
  LoopVerifier verifier_;
};

}  // namespace colrio::backend
