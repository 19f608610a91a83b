#pragma once
// Every setting of the back end (swarm_mapper.hpp), each with its unit and the reason for its default.
#include <cstddef>
#include <cstdint>
#include <map>

#include <Eigen/Core>

#include "colrio/backend/incremental_solver.hpp"
#include "colrio/backend/loop_verifier.hpp"
#include "colrio/backend/range_alignment.hpp"
#include "colrio/backend/range_consistency.hpp"
#include "colrio/io/uwb_signal.hpp"
#include "colrio/place/place_database.hpp"

namespace colrio::backend {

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
  /// Metres and radians: an inter-robot loop between two height groups (height_levelling.hpp)
  /// moves one of them vertically only when the pose it gives is this close to the estimate
  /// horizontally and in rotation. A frame placed by ranges is within decimetres and a few
  /// hundredths of a radian of the truth (the range alignment accepts at most 0.1 m at one sigma),
  /// while a false loop between repeated structures is off by their spacing, metres.
  double height_levelling_gate_m = 1.0, height_levelling_gate_rad = 0.05;
  /// PCM gate for pairs of inter-robot loops, with odometry drift added per metre travelled.
  double pcm_probability = 0.99;
  double drift_per_metre = 0.02;
  // Ranges.
  double min_range = 1.0;         ///< metres: closer ranges are dominated by antenna effects
  /// dB: a range whose radio reports a gap rx_rssi - fp_rssi above this is likely NLOS and dropped
  /// (its pose sample is kept); a range without signal fields is left to the chi-square gate and
  /// GNC. The default is the radio maker's guidance (io::kLikelyNlosRssiGapDb). Letting blocked
  /// ranges through costs more than losing some in line of sight: on a campus mission where one
  /// blocked range in 30 passed, two robots never in line of sight for two minutes sent 19 ranges
  /// a metre long that the graph bent their trajectories to fit (swarm ATE 0.18 m; 0.02 m without).
  float max_rssi_gap_db = io::kLikelyNlosRssiGapDb;
  /// Metres, one sigma. range_sigma: of one range factor. The LOS noise is 0.10 m, but the loops
  /// and the odometry are stated looser than they are (`colrio_bench graph-check` on a campus mission:
  /// normalised error per dof 0.07 and 0.34 at the truth), so ranges stated at their own noise
  /// outweigh them: one campus graph re-solved with its ranges at 0.10 m gave 0.042 m, at 0.15 m
  /// 0.028 m (commit da8de8e).
  /// range_bias_sigma: the constant bias of each robot pair (antenna delays; the radio's specified
  /// accuracy, LinkTrack's +-0.1 m), estimated in the graph as a scalar variable with this prior
  /// (0: none, ranges unbiased). Unmodelled, the pair biases moved drones apart
  /// in height, where a range hardly depends on the height difference. The alignment and the
  /// checks against a proposed frame do not estimate biases and take range_sigma as it is.
  double range_sigma = 0.15;
  double range_bias_sigma = 0.10;
  double range_gate_sigma = 0.5;  ///< metres: estimate uncertainty added for the chi-square gate
  double range_gate_probability = 0.999;
  /// The frame-free test of each robot pair's ranges over short windows (range_consistency.hpp):
  /// blocked ranges read long by amounts that vary, which no gate against an estimate sees before
  /// the robots share a frame, and which no signal field flags on a radio that reports none.
  RangeConsistencySettings range_consistency;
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
  /// The solves (solve_schedule.hpp): every update a local solve around what is new
  /// (incremental_solver.hpp), and GNC-TLS over the whole graph on a snapshot, off the update
  /// path, merged `whole_graph_merge_after_updates` updates later: one after another while the
  /// graph has at most `whole_graph_max_poses` poses, beyond that when a local solve was decided
  /// short of the whole graph with a misfit rejected or a strain left. At once when a robot joins
  /// and in finish(). Bounds on
  /// the problem's size and counts of updates, not the durations of solves, so that two runs of
  /// one input take the same decisions. A campus mission's whole-graph solve took 40 ms at 480
  /// poses; growing as n^1.5 it reaches a quarter of a second near 1500. Three updates are three
  /// keyframe periods of every robot (central_server updates after one keyframe per robot),
  /// about 3 s: ten robots' whole-graph solve took up to 2.5 s at 1000-1500 poses (uncoarsened)
  /// and 0.83 s at 5000 (coarse), and with two updates the merges waited up to 0.5 s for it
  /// (`colrio_bench backend --verbose`).
  IncrementalSolverOptions solver;
  std::size_t whole_graph_max_poses = 1500;
  std::size_t whole_graph_merge_after_updates = 3;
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
  /// Off by default: the residuals show how a class agrees with the rest of the graph, not with
  /// the world. An error a whole class shares (an extrinsic that is off biases every loop alike)
  /// leaves small residuals, and the calibration made the loops of the hard campus 100x too
  /// confident (normalised error at the truth 286 per dof against 3.2 uncalibrated); it helps
  /// clean worlds' NEES but not their accuracy (docs/BENCHMARKS.md, "Noise calibration").
  bool calibrate_noise = false;
  double min_noise_redundancy = 50.0;
};

/// A robot's UWB lever arm (SwarmMapperConfig::antennas), zero when not configured.
inline Eigen::Vector3d antenna_of(const SwarmMapperConfig& config, std::uint16_t robot) {
  const auto it = config.antennas.find(robot);
  return it != config.antennas.end() ? it->second : Eigen::Vector3d::Zero();
}

}  // namespace colrio::backend
