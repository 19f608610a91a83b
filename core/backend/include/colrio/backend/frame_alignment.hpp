#pragma once
// Frame alignment: where a robot that is not yet in the world frame joins it. Three strategies,
// each returning a decision with its reason; none of them changes the graph (joining the world is
// world_joining.hpp, done by the caller with the decision).
//   loop set:    a pairwise-consistent set (PCM) of its inter-robot loops with aligned robots,
//                spread beyond one straight stretch and not contradicted by the UWB ranges.
//   ranges:      its UWB ranges to settled robots alone (range_alignment.hpp), with the start
//                height from the ground when the ranges leave it open;
//   range-guided loops: when that fit is good but weak in some direction or ambiguous, loops
//                verified where its minima put the robot, which must condition the frame.
#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "colrio/backend/loop_closing.hpp"
#include "colrio/backend/mapper_counters.hpp"
#include "colrio/backend/pose_graph.hpp"
#include "colrio/backend/range_alignment.hpp"
#include "colrio/backend/swarm_mapper_config.hpp"
#include "colrio/backend/trajectory_book.hpp"

namespace colrio::backend {

enum class AlignmentReason {
  accepted,
  too_few_loops,         ///< fewer consistent loops than min_loops_to_align
  along_one_stretch,     ///< a consistent set on one straight stretch that the ranges do not confirm
  vetoed_by_ranges,      ///< most of the ranges contradict the set: its loops are rejected
  too_few_ranges,        ///< ranges to settled robots fewer than the range alignment needs
  not_due,               ///< tried before with nearly as many ranges, and the robot has not driven on
  ranges_not_conclusive, ///< the range fit is refused and its residuals rule out guided loops
  near_no_settled_keyframe,  ///< range-guided: no seed puts the robot near a settled keyframe
  ill_conditioned,       ///< range-guided: the loops agree but leave a keyframe placed too loosely
  seeds_disagree,        ///< range-guided: seeds fit with different frames
  ranges_do_not_confirm, ///< range-guided: the frame is not confirmed by the ranges
};
const char* to_string(AlignmentReason reason);

enum class AlignmentStrategy { loop_set, ranges, range_guided_loops };

struct AlignmentDecision {
  AlignmentStrategy strategy = AlignmentStrategy::loop_set;
  AlignmentReason reason = AlignmentReason::too_few_loops;
  Eigen::Isometry3d world_T_odom = Eigen::Isometry3d::Identity();  ///< when accepted
  /// Accepted with a new root (loop set while the world holds one trajectory alone): the world
  /// moves to this trajectory's odometry frame first.
  const Trajectory* new_root = nullptr;
  std::vector<LoopMeasurement> loops;  ///< to add when accepted (inter-robot: GNC decides)
  /// Trajectories the joining one's height was measured against besides the ends of `loops`
  /// (height_levelling.hpp): the references of ranges that conditioned the height; empty when the
  /// height was assumed.
  std::vector<std::size_t> height_measured_against;
  /// Indices into the waiting loops: taken into the graph (as `loops`) or rejected by the decision.
  std::vector<std::size_t> accepted_waiting, rejected_waiting;
  std::vector<std::string> log;  ///< every attempt with its figures
  std::string summary;           ///< the last attempt in one line (MapperCounters::last_*)
  bool accepted() const { return reason == AlignmentReason::accepted; }
};

/// What a strategy reads: the graph's current estimate, the trajectories, and the ranges waiting.
struct AlignmentContext {
  const SwarmMapperConfig& config;
  const TrajectoryBook& book;
  const PoseGraph& graph;
  const std::vector<MapperRange>& ranges;
  LoopCloser& loops;          ///< verifies the range-guided loops
  MapperCounters& counters;   ///< verification counts
};

/// `joining`'s frame from its waiting loops (`waiting`) with aligned trajectories, or, given
/// `new_root` (unaligned, while the world holds one trajectory alone), with `new_root`.
AlignmentDecision align_by_loop_set(const Trajectory& joining, const std::vector<LoopMeasurement>& waiting,
                                    const Trajectory* new_root, const AlignmentContext& context);

/// `joining`'s frame from its ranges to settled robots, then by range-guided loops when that fit
/// is good but not conclusive. Keeps its retry state in `joining`.
AlignmentDecision align_by_ranges(Trajectory& joining, const AlignmentContext& context);

/// `joining`'s frame from loops verified where the range fit's minima (and the last close try's
/// frame) put it: accepted when one frame's loops condition it (SwarmMapperConfig::guided_*) and
/// the ranges confirm it. Keeps its retry state in `joining`.
AlignmentDecision align_by_guided_loops(Trajectory& joining, const RangeAlignment& fit, const AlignmentContext& context);

/// The UWB ranges between `joining` (placed by the proposed `world_T_odom`) and aligned robots
/// (or `reference` alone, whose graph poses are then the world's); `along` are the metres
/// travelled by `joining` at the loops that gave the frame (the drift tolerance grows from them).
struct RangeCheck {
  std::size_t used = 0, disagree = 0;
  double median_residual = 0.0;
  bool agrees(std::size_t min_ranges) const { return used < min_ranges || 2 * disagree <= used; }
  bool confirms(std::size_t min_ranges) const { return used >= min_ranges && 2 * disagree <= used; }
};
RangeCheck check_ranges(const Trajectory& joining, const Eigen::Isometry3d& world_T_odom,
                        const std::vector<double>& along, const Trajectory* reference, const AlignmentContext& context);

}  // namespace colrio::backend
