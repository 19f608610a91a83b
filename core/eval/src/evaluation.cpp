#include "colrio/eval/evaluation.hpp"

#include "colrio/eval/ape.hpp"

#include <stdexcept>

namespace colrio::eval {

namespace {

Association associate(const RobotTrajectories& robot, const EvaluationOptions& options) {
  if (options.matching == Matching::index) return associate_by_index(robot.gt.size(), robot.est.size());
  if (!robot.gt.has_stamps() || !robot.est.has_stamps()) {
    throw std::invalid_argument("matching by time needs timestamps in both trajectories (KITTI files have "
                                "none: match by index)");
  }
  Association association = associate_by_time(robot.gt.stamps, robot.est.stamps, options.max_time_difference);
  if (association.empty()) {
    throw std::invalid_argument("no estimated pose is within " + std::to_string(options.max_time_difference) +
                                " s of a ground-truth pose");
  }
  return association;
}

/// Fills every figure that depends on the chosen transform.
void measure(RobotEvaluation& robot, const PosePairs& raw, const Similarity3& alignment,
             const EvaluationOptions& options) {
  robot.alignment = alignment;
  robot.pairs = aligned(raw, alignment);
  robot.ape_errors = ape_translation_errors(robot.pairs);
  robot.ape = compute_statistics(robot.ape_errors);
  robot.ape_rotation_deg = compute_statistics(ape_rotation_errors_deg(robot.pairs));
  const RelativeErrors rpe = relative_pose_errors(robot.pairs, options.rpe);
  if (!rpe.pairs.empty()) {
    robot.rpe_translation = compute_statistics(rpe.translation);
    robot.rpe_rotation_deg = compute_statistics(rpe.rotation_deg);
  }
  robot.drift = segment_drift(robot.pairs, options.drift);
}

}  // namespace

Evaluation evaluate(const std::vector<RobotTrajectories>& robots, const EvaluationOptions& options) {
  if (robots.empty()) throw std::invalid_argument("nothing to evaluate: no robots");
  Evaluation evaluation;
  evaluation.joint = options.joint;
  std::vector<PosePairs> raw(robots.size());
  evaluation.robots.resize(robots.size());
  for (std::size_t r = 0; r < robots.size(); ++r) {
    const RobotTrajectories& input = robots[r];
    RobotEvaluation& robot = evaluation.robots[r];
    robot.name = input.name;
    robot.gt_poses = input.gt.size();
    robot.est_poses = input.est.size();
    try {
      robot.association = associate(input, options);
      if (robot.association.empty()) throw std::invalid_argument("no pose to compare (empty trajectories)");
      raw[r] = pair_poses(input.gt, input.est, robot.association);
      try {
        robot.own_alignment = fit_alignment(positions(raw[r].est), positions(raw[r].gt), options.alignment);
      } catch (const std::invalid_argument&) {
        if (!options.joint) throw;  // joint mode can still align this robot with the others
      }
      if (robot.own_alignment) {
        robot.own_ape = compute_statistics(ape_translation_errors(aligned(raw[r], *robot.own_alignment)));
      }
    } catch (const std::exception& e) {
      throw std::invalid_argument(input.name + ": " + e.what());
    }
  }

  if (options.joint) {
    std::size_t total = 0;
    for (const PosePairs& p : raw) total += p.size();
    Eigen::Matrix3Xd est(3, static_cast<Eigen::Index>(total));
    Eigen::Matrix3Xd gt(3, static_cast<Eigen::Index>(total));
    Eigen::Index column = 0;
    for (const PosePairs& p : raw) {
      const auto n = static_cast<Eigen::Index>(p.size());
      est.middleCols(column, n) = positions(p.est);
      gt.middleCols(column, n) = positions(p.gt);
      column += n;
    }
    try {
      evaluation.joint_alignment = fit_alignment(est, gt, options.alignment);
    } catch (const std::exception& e) {
      throw std::invalid_argument(std::string("joint alignment: ") + e.what());
    }
  }

  std::vector<double> all_errors;
  for (std::size_t r = 0; r < robots.size(); ++r) {
    RobotEvaluation& robot = evaluation.robots[r];
    measure(robot, raw[r], options.joint ? *evaluation.joint_alignment : *robot.own_alignment, options);
    all_errors.insert(all_errors.end(), robot.ape_errors.begin(), robot.ape_errors.end());
  }
  evaluation.ape = compute_statistics(all_errors);
  return evaluation;
}

}  // namespace colrio::eval
