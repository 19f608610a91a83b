// Reference figures on KITTI 00 (ORB-SLAM2 against ground truth). evo's recorded APE (translation
// part, SE(3) Umeyama, matched by index) from ../shared/data/README.md, which an exact implementation
// matches to 1e-9; and the drift ORB-SLAM2's authors published for the same run.
#include "colrio/eval/alignment.hpp"
#include "colrio/eval/ape.hpp"
#include "colrio/eval/drift.hpp"
#include "colrio/eval/evaluation.hpp"
#include "colrio/eval/statistics.hpp"
#include "colrio/io/trajectory.hpp"

#include <gtest/gtest.h>

using namespace colrio::eval;

namespace {

constexpr double kTolerance = 1e-9;

void expect_evo_figures(const ErrorStatistics& s) {
  EXPECT_NEAR(s.rmse, 1.3034497145650266, kTolerance);
  EXPECT_NEAR(s.mean, 1.1569971285389768, kTolerance);
  EXPECT_NEAR(s.median, 1.065624769555848, kTolerance);
  EXPECT_NEAR(s.stddev, 0.6002822693968323, kTolerance);
  EXPECT_NEAR(s.max, 3.587949120678954, kTolerance);
  EXPECT_NEAR(s.min, 0.06931322021483087, kTolerance);
  EXPECT_NEAR(s.sse, 7715.073440292808, kTolerance);
  EXPECT_EQ(s.count, 4541u);
}

RobotTrajectories kitti_00() {
  RobotTrajectories robot;
  robot.name = "KITTI_00";
  robot.gt = colrio::io::read_kitti(COLRIO_SHARED_DATA "/trajectories/KITTI_00_gt.txt");
  robot.est = colrio::io::read_kitti(COLRIO_SHARED_DATA "/trajectories/KITTI_00_ORB.txt");
  return robot;
}

}  // namespace

TEST(EvoReproduction, Kitti00ApeSe3ByIndex) {
  const RobotTrajectories robot = kitti_00();
  const PosePairs pairs = pair_poses(robot.gt, robot.est, associate_by_index(robot.gt.size(), robot.est.size()));
  const Similarity3 alignment = fit_alignment(positions(pairs.est), positions(pairs.gt), AlignmentKind::se3);
  EXPECT_EQ(alignment.scale, 1.0);
  expect_evo_figures(compute_statistics(ape_translation_errors(aligned(pairs, alignment))));
}

TEST(EvoReproduction, Kitti00ThroughEvaluate) {
  EvaluationOptions options;
  options.alignment = AlignmentKind::se3;
  options.matching = Matching::index;
  for (bool joint : {false, true}) {  // one robot: joint and per-robot alignment are the same thing
    options.joint = joint;
    const Evaluation evaluation = evaluate({kitti_00()}, options);
    ASSERT_EQ(evaluation.robots.size(), 1u);
    expect_evo_figures(evaluation.ape);
    expect_evo_figures(evaluation.robots[0].ape);
    ASSERT_TRUE(evaluation.robots[0].own_ape.has_value());
    expect_evo_figures(*evaluation.robots[0].own_ape);
    // ORB-SLAM2 with loop closure on 00: drift of a few percent at most, over many 100 m segments.
    EXPECT_GT(evaluation.robots[0].drift.segments, 300u);
    EXPECT_GT(evaluation.robots[0].drift.translation_percent, 0.0);
    EXPECT_LT(evaluation.robots[0].drift.translation_percent, 5.0);
  }
}

TEST(EvoReproduction, Kitti00Sim3DoesNotDoWorseThanSe3) {
  // The similarity has one more degree of freedom and minimises the same sum of squares.
  const RobotTrajectories robot = kitti_00();
  const PosePairs pairs = pair_poses(robot.gt, robot.est, associate_by_index(robot.gt.size(), robot.est.size()));
  const auto sse = [&](AlignmentKind kind) {
    const Similarity3 a = fit_alignment(positions(pairs.est), positions(pairs.gt), kind);
    return compute_statistics(ape_translation_errors(aligned(pairs, a))).sse;
  };
  EXPECT_LE(sse(AlignmentKind::sim3), sse(AlignmentKind::se3));
  EXPECT_LT(sse(AlignmentKind::se3), sse(AlignmentKind::none));
}

TEST(KittiDrift, MatchesThePublishedOrbSlam2Figures) {
  // Mur-Artal and Tardos, "ORB-SLAM2" (IEEE T-RO 2017), Table II, sequence 00 (stereo): t_rel 0.70 %,
  // r_rel 0.25 deg/100 m, from the KITTI devkit (segments of 100, 200, ..., 800 m every 10 frames).
  // The figures are published to two digits, hence the tolerances.
  const RobotTrajectories robot = kitti_00();
  const PosePairs pairs = pair_poses(robot.gt, robot.est, associate_by_index(robot.gt.size(), robot.est.size()));
  DriftOptions kitti;
  kitti.segment_lengths = {100, 200, 300, 400, 500, 600, 700, 800};
  const Drift drift = segment_drift(pairs, kitti);
  EXPECT_NEAR(drift.translation_percent, 0.70, 0.005);
  EXPECT_NEAR(drift.rotation_deg_per_m * 100.0, 0.25, 0.005);
  // Drift is measured on relative motion: a rigid alignment of the estimate does not change it.
  const Similarity3 alignment = fit_alignment(positions(pairs.est), positions(pairs.gt), AlignmentKind::se3);
  const Drift aligned_drift = segment_drift(aligned(pairs, alignment), kitti);
  EXPECT_NEAR(aligned_drift.translation_percent, drift.translation_percent, 1e-9);
  EXPECT_EQ(aligned_drift.segments, drift.segments);
}
