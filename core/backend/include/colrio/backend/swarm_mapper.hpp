#pragma once
// The server's collaborative back end, free of any middleware: every robot's keyframes and UWB
// ranges in, one robust pose graph out. It orchestrates its pieces, each in its own header:
//
//   trajectory_book.hpp   keys, keyframes and pose samples of every robot session
//   loop_closing.hpp      place candidates verified by GICP; the intra-robot gate
//   range_intake.hpp      range gates, placement, thinning and pair biases
//   frame_alignment.hpp   where a robot joins the world: loop sets, ranges alone, range-guided loops
//   world_joining.hpp     re-posing a joining robot, its gravity prior
//   height_levelling.hpp  robots whose relative heights were measured; the first loop between others
//   solve_schedule.hpp    whole-graph GNC-TLS or a local solve; the newest keyframes' covariances
//   noise_calibration.hpp the odometry's and the loops' noise from their residuals
//   mapper_outputs.hpp    g2o, range CSV and the merged map
//
//   add_keyframe: odometry factor to the robot's previous keyframe (known inlier); with its cloud,
//                 descriptor into the place database, the keyframe queued for loop detection.
//   add_cloud:    the cloud of a keyframe sent without it: then into the place database and queued.
//   add_range:    kept until both ends can be placed (the peer's samples must reach its time).
//   update:       loops for each queued keyframe (intra-robot ones that agree with the odometry
//                 are known inliers; inter-robot ones between robots in one frame go to GNC, the
//                 others wait for an alignment), alignment of the robots not yet in the world
//                 frame, the ranges whose ends are both in it, then a solve.
//   finish:       a last update and GNC-TLS over the whole graph, the noise calibrated to convergence.
//
// The world frame is the first trajectory's odometry frame, until it is moved to two others that
// share a frame while it is still alone.
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "colrio/backend/loop_closing.hpp"
#include "colrio/backend/mapper_counters.hpp"
#include "colrio/backend/mapper_inputs.hpp"
#include "colrio/backend/mapper_outputs.hpp"
#include "colrio/backend/noise_calibration.hpp"
#include "colrio/backend/pose_graph.hpp"
#include "colrio/backend/range_intake.hpp"
#include "colrio/backend/solve_schedule.hpp"
#include "colrio/backend/swarm_mapper_config.hpp"
#include "colrio/backend/trajectory_book.hpp"
#include "colrio/geometry/point_cloud.hpp"

namespace colrio::backend {

struct AlignmentDecision;

struct TrajectoryEstimate {
  std::uint16_t robot = 0;
  std::uint32_t session = 0;
  bool aligned = false;  ///< in the world frame (else poses are in its own odometry frame)
  std::vector<std::uint32_t> indices;
  std::vector<double> stamps;
  std::vector<Eigen::Isometry3d> world_T_body;
  /// The robot's odometry frame in this one: the rigid transform that best maps the odometry
  /// poses the robot sent onto world_T_body over the whole session (fit_frame), so that the
  /// server's estimate of a keyframe can go back to the robot in its own frame with the drift the
  /// server sees taken out, and no single keyframe's error sets that frame.
  Eigen::Isometry3d world_T_odom = Eigen::Isometry3d::Identity();
  /// Covariance of world_T_body.back() relative to the world's gauge (marginal_covariance.hpp's
  /// tangent): the last whole-graph solve's marginal of this trajectory's newest keyframe then,
  /// carried along the odometry to the newest keyframe now (leaving out the loops and ranges
  /// since, so it errs large); before a whole-graph solve saw the trajectory, carried from its
  /// first keyframe if that is the world's gauge. nullopt while not aligned or else before a
  /// whole-graph solve saw it.
  std::optional<Matrix6d> newest_covariance;
};

/// The rigid transform X minimising sum_i |X a_i - b_i|^2 over rotations (chordal: the nearest
/// rotation to sum_i R(b_i) R(a_i)^T) and then positions (the mean of p(b_i) - R p(a_i)): a frame
/// fitted to paired poses. Both lists must have the same, non-zero size (std::invalid_argument).
Eigen::Isometry3d fit_frame(const std::vector<Eigen::Isometry3d>& a, const std::vector<Eigen::Isometry3d>& b);

class SwarmMapper {
 public:
  explicit SwarmMapper(SwarmMapperConfig config = {});
  ~SwarmMapper();
  SwarmMapper(const SwarmMapper&) = delete;
  SwarmMapper& operator=(const SwarmMapper&) = delete;

  /// Throws std::invalid_argument for a non-finite pose or an index not after the trajectory's last.
  /// A keyframe without its cloud is in the graph at once, and neither loop query nor candidate
  /// until add_cloud brings the cloud.
  void add_keyframe(MapperKeyframe keyframe);
  /// The cloud of a keyframe added without it: kept for submaps and the merged map, and the
  /// keyframe enters place recognition (queried at the next update). The clouds of a trajectory,
  /// with their keyframes or after them, must come in increasing index order (a robot's one
  /// reliable writer delivers them so): the loop spacing compares each query's index with the
  /// last loop's. One that never comes is a gap. Throws std::invalid_argument, the mapper
  /// unchanged, for an unknown keyframe, one that has its cloud, an empty cloud, or a cloud before
  /// the trajectory's newest.
  void add_cloud(MapperCloud cloud);
  void add_range(const MapperRange& range);
  /// Queued for the next update(), where it meets the same tests as a detected loop (intra-robot:
  /// against the odometry; inter-robot: the alignment checks while the robots are not in one
  /// frame, then GNC). Throws std::invalid_argument for an unknown keyframe, a non-finite pose or
  /// a covariance that is not positive definite.
  void add_loop(const MapperLoop& loop);
  MapperUpdate update();
  /// The last update, then GNC-TLS over the whole graph (every loop and range re-weighted): the
  /// final estimate, where local updates may have left a wrongly rejected factor out.
  MapperUpdate finish();

  std::vector<TrajectoryEstimate> estimates() const;
  /// The (robot, session) whose odometry frame is the world: the first trajectory opened, or the
  /// one the world moved to (frame_alignment.hpp, new_root); nullopt before any keyframe.
  std::optional<std::pair<std::uint16_t, std::uint32_t>> world_root() const;
  const MapperCounters& counters() const { return counters_; }
  /// The estimated range bias of each robot pair (lower id first) that has range factors.
  std::map<std::pair<std::uint16_t, std::uint16_t>, double> range_biases() const;
  const PoseGraph& graph() const { return graph_; }
  /// The final graph (vertices by key, every factor of positive weight, fixed vertices).
  void write_g2o(const std::string& path) const;
  /// Every range factor: robot and keyframe index of both ends, measured distance, lever arms,
  /// residual at the final estimate and GNC weight.
  void write_ranges_csv(const std::string& path) const;
  /// The clouds of the aligned keyframes that have them, in the world frame, merged on a voxel
  /// grid of `voxel` metres.
  geometry::PointCloud merged_map(double voxel) const;
  /// The loops and ranges of the current estimate as world-frame segments (mapper_outputs.hpp).
  std::vector<GraphEdge> edges() const { return graph_edges(graph_, book_); }

 private:
  void accept_loop(const LoopMeasurement& loop, MapperUpdate& update);
  /// Before an inter-robot loop enters the graph: levels two height groups it joins (height_levelling.hpp).
  void level(const LoopMeasurement& loop, MapperUpdate& update);
  /// Alignment rounds until no robot joins: a robot that joins may let another join through it.
  void align(MapperUpdate& update);
  /// Applies a strategy's decision: joins the world, takes or rejects its loops, counts and logs it.
  /// True when `joining` joined.
  bool apply(const AlignmentDecision& decision, Trajectory& joining, MapperUpdate& update);
  void solve(MapperUpdate& update, bool poses_moved);
  /// TrajectoryEstimate::newest_covariance of an aligned trajectory.
  std::optional<Matrix6d> newest_covariance(const Trajectory& t) const;

  SwarmMapperConfig config_;  // first: the pieces below keep a reference to it
  PoseGraph graph_;
  TrajectoryBook book_;
  std::size_t world_root_ = 0;  // the trajectory whose odometry frame is the world
  LoopCloser loops_;
  RangeIntake ranges_;
  NoiseCalibration calibration_;
  SolveSchedule schedule_;
  std::vector<Key> pending_queries_;
  std::map<Key, place::ScanContext> descriptors_awaiting_cloud_;  // the place database needs the cloud too
  std::vector<LoopMeasurement> pending_loops_;  // from add_loop
  std::vector<LoopMeasurement> waiting_loops_;  // inter-robot, robots not yet in one frame
  double last_calibration_change_ = 0.0;       // of the noise calibration's last step
  bool graph_changed_ = false, poses_moved_ = false;  // poses_moved_: a robot joined; a local solve would not see it
  MapperCounters counters_;
};

}  // namespace colrio::backend
