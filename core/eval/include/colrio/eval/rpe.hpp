#pragma once
// Relative pose error: how wrong the estimated motion between two instants is, independent of
// where the trajectory sits in the world. Pairs of instants are chosen on the ground truth.
#include "colrio/eval/pose_pairs.hpp"

#include <cstddef>
#include <string>
#include <utility>
#include <vector>

namespace colrio::eval {

enum class DeltaUnit { frames, metres };

/// "frames" or "m" (also "metres", "meters"); parse throws std::invalid_argument.
std::string to_string(DeltaUnit unit);
DeltaUnit parse_delta_unit(const std::string& text);

struct RpeOptions {
  double delta = 1.0;  ///< a whole number of pairs for frames; a distance for metres
  DeltaUnit unit = DeltaUnit::frames;
  /// false: consecutive, non-overlapping steps from the first pose (evo's default);
  /// true: a pair starting at every pose.
  bool all_pairs = false;
};

/// Pairs (i, j) with i < j, indices into PosePairs.
/// frames: j = i + delta; steps start at 0, delta, 2 delta, ... unless all_pairs.
/// metres: j is the first pose at least `delta` metres of ground-truth travel after i; without
/// all_pairs the next step starts at j. Throws std::invalid_argument for delta <= 0 (or a
/// fractional frame count).
std::vector<std::pair<std::size_t, std::size_t>> rpe_pairs(const std::vector<Eigen::Isometry3d>& gt,
                                                           const RpeOptions& options);

struct RelativeErrors {
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  std::vector<double> translation;   ///< metres, |translation of E|
  std::vector<double> rotation_deg;  ///< degrees, angle of E
};

/// E = (gt_i^-1 gt_j)^-1 (est_i^-1 est_j) for every pair, as evo's RPE computes it.
RelativeErrors relative_pose_errors(const PosePairs& pairs, const RpeOptions& options);

}  // namespace colrio::eval
