#pragma once
// Absolute pose error: how far each (aligned) estimate is from its ground-truth pose.
#include "colrio/eval/pose_pairs.hpp"

#include <vector>

namespace colrio::eval {

/// |t_gt - t_est| for each pair, in metres: evo's APE "translation part".
std::vector<double> ape_translation_errors(const PosePairs& pairs);

/// Angle of R_gt^T R_est for each pair, in degrees: evo's APE "rotation angle in degrees".
std::vector<double> ape_rotation_errors_deg(const PosePairs& pairs);

}  // namespace colrio::eval
