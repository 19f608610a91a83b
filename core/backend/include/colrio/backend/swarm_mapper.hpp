#pragma once
// The server's collaborative back-end, free of any middleware: every robot's keyframes and UWB
// ranges in, one robust pose graph out.
//
//   add_keyframe: odometry factor to the robot's previous keyframe (known inlier), descriptor into
//                 the place database, the keyframe queued for loop detection.
//   add_range:    kept until both ends can be placed (the peer's samples must reach its time).
//   update:       for each queued keyframe, Scan Context++ candidates, each verified by GICP
//                 against a submap around the candidate; intra-robot loops that agree with the
//                 odometry become known inliers; inter-robot loops between robots not yet in one
//                 frame wait until a pairwise-consistent set of them (PCM), spread beyond one
//                 straight stretch and not contradicted by the UWB ranges, fixes the joining
//                 robot's frame (while the first robot is alone in the world, such a set between
//                 two others moves the world to them); after that every new loop and range is
//                 weighted by GNC-TLS over the whole graph while that fits a time budget, then in
//                 a local solve around it (incremental_solver.hpp; the whole graph again when a
//                 robot joins). Ranges are gated (minimum range, signal quality, chi-square
//                 against the current estimate) and thinned to one per robot pair and pair of
//                 keyframes; each robot pair's constant range bias is a scalar variable of the
//                 graph. Range alignments use only robots aligned before the update.
//   finish:       a last update and GNC-TLS over the whole graph.
//
// Keys: trajectory t (a robot session; a robot that restarts gets a new one) and keyframe index i
// pack into t << 32 | i. The world frame is the first trajectory's odometry frame, until it is
// moved to two others that share a frame while it is still alone.
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <tuple>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "colrio/backend/incremental_solver.hpp"
#include "colrio/backend/loop_verifier.hpp"
#include "colrio/backend/pose_graph.hpp"
#include "colrio/backend/range_alignment.hpp"
#include "colrio/geometry/point_cloud.hpp"
#include "colrio/place/place_database.hpp"
#include "colrio/place/scan_context.hpp"

namespace colrio::backend {

struct MapperKeyframe {
  std::uint16_t robot = 0;
  std::uint32_t session = 0;
  std::uint32_t index = 0;
  double stamp = 0.0;
  Eigen::Isometry3d odom_T_body = Eigen::Isometry3d::Identity();
  Matrix6d relative_covariance = Matrix6d::Identity() * 1e-4;  ///< of the motion from the previous keyframe
  geometry::PointCloud cloud;                  ///< body frame, decoded
  std::optional<place::ScanContext> descriptor;  ///< nullopt: kept aside from place recognition
};

struct MapperRange {
  std::uint16_t robot = 0;  ///< measuring robot
  std::uint32_t session = 0;
  std::uint16_t peer = 0;
  double stamp = 0.0;
  double distance = 0.0;
  float quality = -1.0f;  ///< [0, 1], negative when unknown
  std::uint32_t keyframe_index = 0;
  Eigen::Isometry3d keyframe_T_body = Eigen::Isometry3d::Identity();
};

/// A loop closure verified outside the mapper (another detector, a replayed log, a test):
/// candidate keyframe a, query keyframe b, the measured a_T_b and its covariance as a verifier
/// reports it, in (rotation, translation) order. The mapper treats it like one it verified itself.
struct MapperLoop {
  std::uint16_t robot_a = 0;
  std::uint32_t session_a = 0, index_a = 0;
  std::uint16_t robot_b = 0;
  std::uint32_t session_b = 0, index_b = 0;
  Eigen::Isometry3d a_T_b = Eigen::Isometry3d::Identity();
  Matrix6d covariance = Matrix6d::Identity() * 1e-4;
};

struct SwarmMapperConfig {
  bool loops = true;   ///< place recognition and loop closures
  bool ranges = true;  ///< UWB range factors
  /// Place recognition; two candidates per keyframe (the best rarely is not among them).
  place::QueryOptions place = [] {
    place::QueryOptions o;
    o.max_candidates = 2;
    return o;
  }();
  /// After a loop between two trajectories is accepted, the next this many query keyframes of the
  /// same pair are not verified: consecutive loops along a shared street add little and each
  /// verification costs tens of milliseconds.
  std::uint32_t loop_spacing = 3;
  /// Loop verification (loop_verifier.hpp) of the query keyframe against the candidate and this
  /// many keyframes on each side of it, placed with the candidate trajectory's current estimate.
  /// Keyframes are about 1 m apart, so the submap spans some 16 m of path. Drones need that much:
  /// their clouds hold ground only far out, in rings metres apart, and the neighbours fill the
  /// gaps (drone revisits: overlap within 0.5 m 0.37-0.78 with 3 either side, 0.63-0.89
  /// with 8; LoopVerifier tests). It doubles the submap's cost (about 30 -> 60 ms).
  int submap_neighbours = 8;
  LoopVerifierSettings verification;
  /// Added to every verified loop's covariance, metres and radians: the verifier treats points
  /// as independent and is optimistic. Measured on a whole three-robot campus mission (colrio_bench
  /// graph-check): accepted loops are off the true relative pose by 3.5 mm / 0.33 mrad (median),
  /// 7.6 mm at the 90th percentile. A floor far above that (it was 0.1 m) makes loops weaker than
  /// the odometry and the ranges, and the graph bends to fit range noise (swarm ATE 0.136 m, and
  /// 0.037 m with the loops' true weight).
  double loop_sigma_m = 0.01, loop_sigma_rad = 0.001;
  /// The tolerance with which a loop is compared with the current estimate (intra-robot gate,
  /// PCM between inter-robot loops), on top of the drift below: it covers the estimate's own
  /// error where the loop's noise is small.
  double loop_gate_sigma_m = 0.1, loop_gate_sigma_rad = 0.01;
  /// Inter-robot loops in one consistent set needed before a robot's frame is fixed by them.
  std::size_t min_loops_to_align = 2;
  /// Radians: a set of loops where the joining robot's direction of travel differs by less than
  /// this lies along one straight stretch, where repeated structure aliases: it waits until a turn
  /// or the UWB ranges confirm it. In straight tunnels the direction between keyframes
  /// wanders by up to 7 degrees; at a junction and along drones' loops the sets span 50-90.
  /// A false shift of one tunnel segment (12 m) along one axis is 6 m across another 30 degrees
  /// away, where PCM allows decimetres. (A ring-shaped tunnel, which aliases by a rotation, would
  /// defeat this test; no scenario has one.)
  double min_loop_turn_rad = 0.5236;  // 30 degrees
  /// A consistent set of loops is refused when most of at least this many UWB ranges between the
  /// joining robot and aligned robots disagree with the frame it gives, and confirmed when most
  /// of them agree.
  std::size_t min_ranges_to_veto = 5;
  /// Radians. Every odometry frame is gravity-aligned, so a robot joining the world keeps the roll
  /// and pitch its odometry gives: a prior on its first keyframe pins them at this sigma (the
  /// tilt that an accelerometer bias of 0.02 m/s^2 fakes is 2 mrad) and leaves yaw and position
  /// free. Without it nothing in a graph of odometry and ranges fixes a robot's tilt, and the
  /// range noise tilted whole trajectories by 10-20 degrees (robots far apart on open ground).
  double gravity_sigma_rad = 0.005;
  /// PCM gate for pairs of inter-robot loops, with odometry drift added per metre travelled.
  double pcm_probability = 0.99;
  double drift_per_metre = 0.02;
  // Ranges.
  double min_range = 1.0;         ///< metres: closer ranges are dominated by antenna effects
  /// Below: likely NLOS, dropped. Midway between the radio's mean quality in line of sight (0.85)
  /// and when blocked (0.35), which with their equal spread (0.08) makes both errors equally rare
  /// (3.1 sigma). At 0.5 one blocked range in 30 passed: on a campus mission, 86 of 2675, and two robots
  /// never in line of sight for two minutes sent 19 ranges a metre long that the
  /// graph bent their trajectories to fit (0.18 m swarm ATE; 0.02 m without those ranges).
  float min_quality = 0.6f;
  /// Metres, one sigma. range_sigma: of one range factor. The LOS noise is 0.10 m, but the loops
  /// and the odometry are stated looser than they are (`colrio_bench graph-check` on a campus mission:
  /// normalised error per dof 0.07 and 0.34 at the truth), so ranges stated at their own noise
  /// outweigh them: one campus graph re-solved with its ranges at 0.10 m gave 0.042 m, at 0.15 m
  /// 0.028 m (docs/BENCHMARKS.md, 2026-12-22).
  /// range_bias_sigma: the constant bias of each robot pair (antenna delays; the radio's specified
  /// accuracy, LinkTrack's +-0.1 m), estimated in the graph as a scalar variable with this prior
  /// (0: none, ranges unbiased). Unmodelled, the pair biases moved drones apart
  /// in height, where a range hardly depends on the height difference. The alignment and the
  /// checks against a proposed frame do not estimate biases and take range_sigma as it is.
  double range_sigma = 0.15;
  double range_bias_sigma = 0.10;
  double range_gate_sigma = 0.5;  ///< metres: estimate uncertainty added for the chi-square gate
  double range_gate_probability = 0.999;
  /// Seconds. Every range carries its measuring robot's body pose at the range time (keyframe
  /// plus odometry offset), so a robot's ranges sample its trajectory at 10 Hz per peer. The
  /// other end of a range is interpolated between its robot's samples, and only where two of
  /// them are at most this far apart: over 0.25 s an acceleration of 2 m/s^2 bends the path by
  /// 1.6 cm, while between keyframes a metre apart it bends by decimetres.
  double max_sample_gap_s = 0.25;
  /// Frame alignment from ranges alone (range_alignment.hpp) for a robot that no loop has joined
  /// yet, retried whenever the ranges to an aligned robot have grown by this factor.
  RangeAlignmentOptions range_alignment;
  double range_alignment_growth = 1.5;
  /// Range-guided loops, for a range alignment that fits and is unambiguous but weak in some
  /// direction (a robot in a straight tunnel, whose ranges fix its place along the axis
  /// but hardly across it, and whose place candidates alias between identical segments). Its
  /// frame puts the joining robot's keyframes beside settled robots' keyframes: up to
  /// `guided_verifications` such pairs, evenly along the joining path and at most
  /// `guided_radius_m` apart (the verifier's coarse stage), are verified by GICP from that frame.
  /// The loops within the alignment's uncertainty fix the directions the ranges leave weak; an
  /// alias (a segment away, a half turn) is many sigma off in the ranges' strong directions.
  /// The frame is accepted when it places every keyframe of the joining robot to this (metres,
  /// worst axis, one sigma): 3 sigma well inside the verifier's 2 m coarse stage, so that the
  /// loops found after it verify and the joint solve with them converges. Its yaw acts through the
  /// lever of the whole path: two loops close together in a 160 m tunnel leave metres at its ends.
  std::size_t guided_verifications = 12;
  double guided_radius_m = 2.0;
  double guided_max_keyframe_sigma_m = 0.3;
  /// After consistent loops that did not yet condition the frame, the alignment is retried once
  /// the joining robot has this many keyframes more (its shared path has grown).
  std::size_t guided_retry_keyframes = 10;
  /// Ranges given to one alignment attempt at most, evenly spread over time: the per-pair bias
  /// makes ranges of one pair correlated, so thousands say little more than hundreds.
  std::size_t max_alignment_ranges = 400;
  /// Ranges kept while their robots are not in one frame yet (oldest dropped beyond).
  std::size_t max_waiting_ranges = 100000;
  /// UWB antenna in each robot's body frame (robot id -> lever arm); missing ids use zero.
  std::map<std::uint16_t, Eigen::Vector3d> antennas;
  /// The solves: GNC-TLS over the whole graph at each update while the last one took at most
  /// `whole_graph_budget_ms` (a quarter of central_server's one-second update period), then local
  /// around what is new (incremental_solver.hpp); the whole graph again when a robot joins and in
  /// finish().
  IncrementalSolverOptions solver;
  double whole_graph_budget_ms = 250.0;
  /// Re-estimate the odometry's and the loop closures' noise from the residuals
  /// (variance_components.hpp) after every whole-graph solve and, to convergence, in finish().
  /// The front end states one fixed noise model for every scenario, and the verifier's Hessian
  /// is optimistic: at the true poses the odometry's normalised error per dof is 0.34 on
  /// a campus mission of ground robots and 2.0 on a swarm of drones, the loops' 0.06 on the campus (colrio_bench
  /// graph-check). Each class (the loops, and each robot's odometry on its own: scans that hold
  /// a robot's motion weakly, along a plain tunnel, make its odometry worse than the others') is
  /// scaled by what its residuals support, once that class has `min_noise_redundancy` degrees of
  /// freedom checked by the others (the estimate's relative error is about sqrt(2 / redundancy):
  /// 20 % at 50). The ranges keep range_sigma:
  /// their errors are correlated along a pair's ranges (a bias that drifts, multipath), so their
  /// scatter understates them, and scaled to it they outweighed the rest (graph-check re-solves
  /// of a drone swarm and of ground robots on open ground: 0.092 -> 0.103 m and 0.33 -> 0.37 m).
  bool calibrate_noise = true;
  double min_noise_redundancy = 50.0;
};

struct MapperCounters {
  std::size_t keyframes = 0, keyframes_without_descriptor = 0;
  std::size_t candidates = 0, verified = 0, skipped_near_loop = 0;
  std::map<std::string, std::size_t> verification_rejections;  ///< by LoopDecision
  std::size_t intra_accepted = 0, intra_rejected = 0, inter_accepted = 0, inter_rejected = 0;
  std::size_t inter_waiting = 0;  ///< inter-robot loops kept until their robots share a frame
  std::size_t gnc_loop_outliers = 0, gnc_range_outliers = 0;  ///< inter-robot loops and ranges weighted zero now
  std::size_t ranges_received = 0, ranges_added = 0, ranges_low_quality = 0, ranges_too_short = 0,
              ranges_gated = 0, ranges_thinned = 0, ranges_unplaceable = 0, ranges_waiting = 0,
              ranges_unsampled = 0, ranges_invalid = 0;
  std::size_t ranges_waiting_for_alignment = 0;  ///< of ranges_waiting: an end's robot not yet in the world frame
  std::size_t alignments = 0, range_alignments = 0, range_alignment_attempts = 0;
  std::size_t alignments_vetoed_by_ranges = 0;  ///< consistent loop sets the ranges contradicted
  std::size_t range_guided_alignments = 0;      ///< by a range alignment and the loops it guided
  std::size_t world_moves = 0;  ///< the world moved from the lone first trajectory to two others
  std::string last_range_alignment;  ///< outcome of the last attempt, with its figures
  std::string last_alignment;        ///< the last consistent loop set found, its range check and outcome
  std::size_t solves = 0, whole_graph_solves = 0;
  /// Products of the noise re-estimates so far (SwarmMapperConfig::calibrate_noise): the stated
  /// information of each robot's odometry (its latest session; robots not calibrated yet are
  /// absent) and of the loop closures is multiplied by these in the graph.
  std::map<std::uint16_t, double> odometry_information_scale;
  double loop_information_scale = 1.0;
  std::size_t noise_calibration_failures = 0;  ///< steps skipped because the graph's information was singular
};

struct MapperUpdate {
  bool solved = false;
  double solve_ms = 0.0, loops_ms = 0.0;
  std::size_t new_loops = 0, new_ranges = 0;
  std::vector<std::uint16_t> newly_aligned;  ///< robots whose frame was fixed in this update
  std::vector<std::string> alignment_log;    ///< every alignment attempt of this update, with its figures
};

struct TrajectoryEstimate {
  std::uint16_t robot = 0;
  std::uint32_t session = 0;
  bool aligned = false;  ///< in the world frame (else poses are in its own odometry frame)
  Eigen::Isometry3d world_T_odom = Eigen::Isometry3d::Identity();  ///< newest keyframe's correction
  std::vector<std::uint32_t> indices;
  std::vector<double> stamps;
  std::vector<Eigen::Isometry3d> world_T_body;
};

class SwarmMapper {
 public:
  explicit SwarmMapper(SwarmMapperConfig config = {});
  ~SwarmMapper();
  SwarmMapper(const SwarmMapper&) = delete;
  SwarmMapper& operator=(const SwarmMapper&) = delete;

  /// Throws std::invalid_argument for a non-finite pose or an index not after the trajectory's last.
  void add_keyframe(MapperKeyframe keyframe);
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
  const MapperCounters& counters() const { return counters_; }
  /// The estimated range bias of each robot pair (lower id first) that has range factors.
  std::map<std::pair<std::uint16_t, std::uint16_t>, double> range_biases() const;
  const PoseGraph& graph() const { return graph_; }
  /// The final graph (vertices by key, every factor of positive weight, fixed vertices).
  void write_g2o(const std::string& path) const;
  /// Every range factor: robot and keyframe index of both ends, measured distance, lever arms,
  /// residual at the final estimate and GNC weight.
  void write_ranges_csv(const std::string& path) const;
  /// Aligned keyframes' clouds in the world frame, merged on a voxel grid of `voxel` metres.
  geometry::PointCloud merged_map(double voxel) const;

 private:
  struct Trajectory;
  struct Loop;
  Trajectory& trajectory_of(std::uint16_t robot, std::uint32_t session);
  void detect_loops(Key query, MapperUpdate& update);
  void accept_loop(const Loop& loop, MapperUpdate& update);
  Matrix6d loop_information(const Matrix6d& verifier_covariance) const;
  /// GICP of the query keyframe against a submap around the candidate from candidate_T_query = `initial`.
  /// `seeded` (the start known from the ranges): LoopVerifier's seeded verification, and a loop
  /// weak along one horizontal direction keeps no information along it.
  std::optional<Loop> verify(Key query, Key candidate, const Eigen::Isometry3d& initial, bool seeded = false);
  /// Aligned before this update (so its poses have been solved with its factors).
  bool settled(const Trajectory& t, const MapperUpdate& update) const;
  /// Aligns `joining` by a consistent set of its loops with aligned trajectories, or, given
  /// `new_root` (unaligned, while the world holds one trajectory alone), with `new_root`, which then
  /// becomes the world in the lone trajectory's place.
  void try_align(Trajectory& joining, MapperUpdate& update, Trajectory* new_root = nullptr);
  /// Moves `joining` into the world by world_T_odom and frees it there, under its gravity prior.
  void join_world(Trajectory& joining, const Eigen::Isometry3d& world_T_odom, MapperUpdate& update);
  void place_ranges(MapperUpdate& update);
  /// Local solve around the new factors, or the whole graph's GNC-TLS.
  void solve(MapperUpdate& update, bool whole_graph);
  /// One variance-component step for the odometry and the loops; returns the largest relative
  /// change of a scale (0 when neither class has the redundancy yet).
  double calibrate_noise();
  /// A loop closure into the graph with the current loop information scale.
  void add_loop_factor(const Loop& loop, bool known_inlier);
  void try_align_by_ranges(Trajectory& joining, MapperUpdate& update);
  /// The z of world_T_odom that puts `joining`'s start as high above the ground as its LiDAR saw
  /// it, over the ground under the references' starts; 0 when a height is unknown.
  double start_height_offset(const Trajectory& joining, const std::set<const Trajectory*>& references) const;
  /// See SwarmMapperConfig::guided_verifications: aligns `joining` when the loops verified where
  /// one of the alignment's minima puts it (and no other) make its frame well conditioned and the
  /// ranges confirm it.
  void align_by_guided_loops(Trajectory& joining, const RangeAlignment& alignment, MapperUpdate& update);
  struct GuidedLoops;
  /// The loops verified where the frame `seed` (x, y, z, yaw; with covariance) puts `joining`.
  GuidedLoops guided_loops(const Trajectory& joining, const Eigen::Vector4d& seed, const Eigen::Matrix4d& seed_covariance,
                           const MapperUpdate& update);
  const Trajectory* peer_trajectory(const MapperRange& range) const;
  Eigen::Vector3d antenna(std::uint16_t robot) const;  ///< lever arm, zero when not configured
  /// Keeps the measuring robot's body pose at the range time (see max_sample_gap_s); false
  /// while its keyframe has not arrived.
  bool sample(const MapperRange& range);
  /// t's body pose at `stamp` from its samples (in its odometry frame, or in the world with the
  /// current estimate); nullopt outside them or where they are more than max_sample_gap_s apart.
  std::optional<Eigen::Isometry3d> body_at(const Trajectory& t, double stamp, bool world) const;
  /// The UWB ranges between `joining` and aligned robots (or `reference` alone, whose graph poses
  /// are then the world's) against its frame `world_T_odom`; `along` are the metres travelled by
  /// `joining` at the loops that gave it.
  struct RangeCheck {
    std::size_t used = 0, disagree = 0;
    double median_residual = 0.0;
    bool agrees(std::size_t min_ranges) const { return used < min_ranges || 2 * disagree <= used; }
    bool confirms(std::size_t min_ranges) const { return used >= min_ranges && 2 * disagree <= used; }
  };
  RangeCheck check_ranges(const Trajectory& joining, const Eigen::Isometry3d& world_T_odom,
                          const std::vector<double>& along, const Trajectory* reference = nullptr) const;
  Eigen::Isometry3d odom_pose(Key key) const;

  SwarmMapperConfig config_;
  PoseGraph graph_;
  place::PlaceDatabase places_;
  LoopVerifier verifier_;
  std::vector<std::unique_ptr<Trajectory>> trajectories_;
  std::map<std::pair<std::uint16_t, std::uint32_t>, std::size_t> trajectory_ids_;
  std::vector<Key> pending_queries_;
  std::vector<Loop> pending_loops_;  // from add_loop
  std::vector<MapperRange> pending_ranges_;
  std::vector<MapperRange> unsampled_ranges_;  // their keyframe had not arrived
  std::vector<std::unique_ptr<Loop>> waiting_loops_;  // inter-robot, robots not yet in one frame
  // Thinning: one range per ordered pair of trajectories and pair of keyframes (the measuring
  // robot's and the peer's nearest), so a robot that stops keeps being ranged to from one that
  // moves, and measures to it, once per keyframe of the mover.
  std::set<std::tuple<std::size_t, std::size_t, std::uint32_t, std::size_t>> range_slots_;
  std::map<std::pair<std::size_t, std::size_t>, std::uint32_t> last_loop_query_;      // spacing
  std::vector<FactorId> range_factors_;
  std::vector<FactorId> loop_factors_;  // for calibrate_noise (the odometry's: per trajectory)
  std::map<std::pair<std::uint16_t, std::uint16_t>, Key> range_bias_keys_;  // robot pair -> scalar key
  std::map<std::size_t, std::size_t> range_alignment_tried_;  // joining trajectory -> ranges at its last try
  std::map<std::size_t, std::size_t> guided_retry_at_;  // joining trajectory -> keyframes for the next guided try
  std::map<std::size_t, std::pair<Eigen::Vector4d, Eigen::Matrix4d>> guided_last_;  // its last close frame, covariance
  IncrementalSolver solver_;
  double last_whole_solve_ms_ = 0.0;  // duration of the last whole-graph GNC-TLS
  double last_calibration_change_ = 0.0;  // of calibrate_noise's last step
  bool graph_changed_ = false, whole_graph_ = false;  // whole_graph_: poses were moved (a robot joined)
  MapperCounters counters_;
};

}  // namespace colrio::backend
