#pragma once
// Height groups: which robots' heights relative to each other the graph has measured.
//
// Ranges between antennas at one height are even in the height offset between the two robots, so
// a robot joined by ranges alone takes that offset from an assumption (the ground taken as level
// between the robots' starts, range_only_alignment.cpp), which is metres off on sloping ground.
// Such a robot starts a height group of its own; a robot placed by loops, or by ranges that
// condition the height, joins the groups of the robots it was placed against. An inter-robot loop
// between two groups is the first measurement of their offset, but GNC weighs it against the
// graph as it stands: held at the assumed height by thousands of ranges, correct loops metres off
// in height alone were rejected, and every later loop between the two groups with them (a
// simulated mission over sloping ground: two loops, 4 and 5 m off, swarm ATE 2.0 m instead of
// 0.26 m). So when the loop agrees with the estimate in every other direction, one group is first
// moved vertically onto it, and the groups merge.
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "colrio/backend/loop_closing.hpp"
#include "colrio/backend/pose_graph.hpp"
#include "colrio/backend/swarm_mapper_config.hpp"
#include "colrio/backend/trajectory_book.hpp"

namespace colrio::backend {

/// Puts `joined` (just aligned) in a height group of its own, then merges it with the group of
/// each trajectory in `measured_against`.
void assign_height_group(Trajectory& joined, const std::vector<std::size_t>& measured_against, TrajectoryBook& book);

struct HeightLevelling {
  double shift_m = 0.0;  ///< vertical shift applied to the moved group
  std::string summary;   ///< what was done or why not, with its figures
};

/// For an inter-robot loop between two aligned trajectories of different height groups: when the
/// pose the loop gives its `b` end is within SwarmMapperConfig::height_levelling_gate_m
/// horizontally and height_levelling_gate_rad in rotation of the graph's estimate, shifts every
/// keyframe of one group by the vertical difference (the group without `world_root`, else the one
/// with fewer keyframes: the smaller change to the world) and merges the groups. nullopt when both
/// ends share a group (nothing to learn about heights); a summary without a shift when the gate
/// refused the loop (the groups stay apart and GNC judges the loop as any other).
std::optional<HeightLevelling> level_heights(const LoopMeasurement& loop, std::size_t world_root,
                                             const SwarmMapperConfig& config, TrajectoryBook& book, PoseGraph& graph);

}  // namespace colrio::backend
