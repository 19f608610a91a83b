#pragma once
// Evaluation of one or several robots' estimates against ground truth: association, alignment
// (each robot on its own, or one transform for the whole swarm), APE, RPE and drift.
#include "colrio/eval/alignment.hpp"
#include "colrio/eval/association.hpp"
#include "colrio/eval/drift.hpp"
#include "colrio/eval/pose_pairs.hpp"
#include "colrio/eval/rpe.hpp"
#include "colrio/eval/statistics.hpp"
#include "colrio/io/trajectory.hpp"

#include <optional>
#include <string>
#include <vector>

namespace colrio::eval {

struct RobotTrajectories {
  std::string name;
  io::Trajectory gt;
  io::Trajectory est;
};

struct EvaluationOptions {
  AlignmentKind alignment = AlignmentKind::se3;
  Matching matching = Matching::time;
  double max_time_difference = 0.01;  ///< seconds, for Matching::time (evo's default)
  /// One transform for all robots, fitted on every robot's pairs together: the figure that shows
  /// whether the robots agree with each other (their estimates share one world frame).
  bool joint = false;
  RpeOptions rpe;
  DriftOptions drift;
};

struct RobotEvaluation {
  std::string name;
  std::size_t gt_poses = 0;
  std::size_t est_poses = 0;
  Association association;

  /// Fitted on this robot alone, and its APE. Empty only in joint mode when this robot's own pairs
  /// cannot fix a transform (e.g. it drove a straight line); outside joint mode that is an error.
  std::optional<Similarity3> own_alignment;
  std::optional<ErrorStatistics> own_ape;

  /// The transform the figures below use: the joint one in joint mode, otherwise own_alignment.
  Similarity3 alignment;
  PosePairs pairs;                      ///< associated poses, estimate moved by `alignment`
  std::vector<double> ape_errors;       ///< translation error of each pair, metres
  ErrorStatistics ape;                  ///< of ape_errors
  ErrorStatistics ape_rotation_deg;
  std::optional<ErrorStatistics> rpe_translation;  ///< empty when no pair is `delta` apart
  std::optional<ErrorStatistics> rpe_rotation_deg;
  Drift drift;
};

struct Evaluation {
  bool joint = false;
  std::optional<Similarity3> joint_alignment;  ///< set in joint mode
  /// Over every robot's ape_errors together: the joint figure in joint mode, otherwise the errors of
  /// the separately aligned robots pooled. With one robot both are that robot's figure.
  ErrorStatistics ape;
  std::vector<RobotEvaluation> robots;
};

/// Throws std::invalid_argument naming the robot when a robot has no associated pair, its
/// trajectories cannot be matched as asked (time matching without stamps, index matching with
/// different lengths), or the alignment is undetermined.
Evaluation evaluate(const std::vector<RobotTrajectories>& robots, const EvaluationOptions& options);

}  // namespace colrio::eval
