#pragma once
// What the back end reports: running counts of its decisions, and what one update did.
#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace colrio::backend {

struct MapperCounters {
  std::size_t keyframes = 0, keyframes_without_descriptor = 0;
  std::size_t keyframes_awaiting_cloud = 0;  ///< in the graph, no cloud yet: neither loop query nor candidate
  std::size_t clouds_late = 0;               ///< clouds that came after their keyframe (SwarmMapper::add_cloud)
  std::size_t candidates = 0, verified = 0, skipped_near_loop = 0;
  std::map<std::string, std::size_t> verification_rejections;  ///< by LoopDecision
  std::size_t intra_accepted = 0, intra_rejected = 0, inter_accepted = 0, inter_rejected = 0;
  std::size_t inter_waiting = 0;  ///< inter-robot loops kept until their robots share a frame
  std::size_t gnc_loop_outliers = 0, gnc_range_outliers = 0;  ///< inter-robot loops and ranges weighted zero now
  std::size_t ranges_received = 0, ranges_added = 0, ranges_likely_nlos = 0, ranges_too_short = 0,
              ranges_gated = 0, ranges_thinned = 0, ranges_unplaceable = 0, ranges_waiting = 0,
              ranges_unsampled = 0, ranges_invalid = 0;
  /// Ranges of windows the consistency test (range_consistency.hpp) found blocked, and those it
  /// could not test (too few in their window, or late for it).
  std::size_t ranges_inconsistent = 0, ranges_untested = 0;
  std::size_t ranges_waiting_for_alignment = 0;  ///< of ranges_waiting: an end's robot not yet in the world frame
  std::size_t alignments = 0, range_alignments = 0, range_alignment_attempts = 0;
  std::size_t alignments_vetoed_by_ranges = 0;  ///< consistent loop sets the ranges contradicted
  std::size_t range_guided_alignments = 0;      ///< by a range alignment and the loops it guided
  std::size_t world_moves = 0;  ///< the world moved from the lone first trajectory to two others
  std::size_t height_levellings = 0;  ///< height groups moved onto a loop between them (height_levelling.hpp)
  std::string last_range_alignment;  ///< outcome of the last attempt, with its figures
  std::string last_alignment;        ///< the last consistent loop set found, its range check and outcome
  std::size_t solves = 0, whole_graph_solves = 0;
  std::size_t marginals_failed = 0;  ///< whole-graph solves whose information was singular: no covariances from them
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

}  // namespace colrio::backend
