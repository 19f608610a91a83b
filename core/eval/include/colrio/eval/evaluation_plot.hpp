#pragma once
// The standard figures of an evaluation: a top view of every robot's aligned estimate against its
// ground truth, one colour per robot (truth dashed), and the translation error over time. The top
// view shows the two axes along which the ground truth spreads most (x-y with z up; x-z for KITTI).
#include "colrio/eval/evaluation.hpp"
#include "colrio/eval/svg_plot.hpp"

#include <vector>

namespace colrio::eval {

/// Two panels for render_svg/write_svg. `robots` are the inputs given to evaluate(), in the same
/// order; whole trajectories are drawn, not only the associated poses. The error panel's x axis is
/// seconds since the earliest ground-truth stamp, or the pose index when there are no stamps.
std::vector<LinePlot> evaluation_plots(const std::vector<RobotTrajectories>& robots, const Evaluation& evaluation);

}  // namespace colrio::eval
