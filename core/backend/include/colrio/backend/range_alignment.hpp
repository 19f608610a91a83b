#pragma once
// Frame alignment of a robot from UWB ranges alone (DESIGN.md section 4): the 4-DoF transform
// world_T_odom (x, y, z, yaw; gravity makes roll and pitch known) that puts a peer robot's
// odometry frame into the world frame of a reference robot, from the ranges between them.
//
// Each range k at time t_k gives e_k = |Rz(yaw) q_k + t - a_k| - r_k, with a_k the reference
// antenna in the world and q_k the peer antenna in the peer's odometry frame, both from the poses
// interpolated at t_k between their bracketing poses. The robust (Cauchy) least squares is solved
// by Levenberg-Marquardt from a grid of starts; the best minimum is accepted only when it is
// determined: enough ranges, a well-conditioned information matrix, and no distinct second
// minimum nearly as good (the mirror solutions of straight-line motion are rejected, not guessed).
//
// Stateless, so the server calls it again as ranges arrive, passing the previous result as an
// extra start; a few hundred ranges cost a few milliseconds.
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace colrio::backend {

struct StampedPose {
  double time = 0.0;  ///< s
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
};
/// Poses in non-decreasing time order.
using StampedTrajectory = std::vector<StampedPose>;

/// Throws std::invalid_argument naming `what` and the pose index for a non-finite time or pose, or
/// a time earlier than the one before.
void check_trajectory(const StampedTrajectory& trajectory, const std::string& what);

/// The pose at `time` between its two bracketing poses (translation linear, rotation slerp), or
/// nullopt outside [front().time, back().time]. Of poses sharing a time, the last one counts.
std::optional<Eigen::Isometry3d> interpolate_pose(const StampedTrajectory& trajectory, double time);

/// Index of the pose nearest in time (the earlier on a tie); nullopt outside the time span.
std::optional<std::size_t> nearest_pose(const StampedTrajectory& trajectory, double time);

/// One UWB range between the reference robot's antenna and the peer's.
struct UwbRange {
  double time = 0.0;      ///< s, on the same clock as both trajectories
  double range = 0.0;     ///< m
  double variance = 0.0;  ///< m^2
  Eigen::Vector3d arm_reference = Eigen::Vector3d::Zero();  ///< antenna in the reference body frame
  Eigen::Vector3d arm_peer = Eigen::Vector3d::Zero();       ///< antenna in the peer body frame
};

struct RangeAlignmentOptions {
  /// Fix the z of world_T_odom to this value instead of estimating it. Needed for robots that all
  /// move at one height with antennas at one height: a range is then even in the z offset (zero
  /// gradient at the truth), z has no information and the estimate would rightly be rejected.
  std::optional<double> known_z;
  /// Starts: yaw_starts yaws evenly over the circle, times translation_starts positions of the
  /// peer on the sphere (circle, for known z) of one measured range around the reference. The
  /// basin of a range problem spans tens of degrees in yaw, so 30-degree steps reach every minimum.
  int yaw_starts = 12;
  int translation_starts = 8;
  /// Cauchy scale on the normalised residual e / sigma: a 3-sigma residual weighs one half, the
  /// large positive NLOS errors of UWB almost nothing, Gaussian noise is barely touched.
  double cauchy_scale = 3.0;
  int max_iterations = 100;
  /// Ranges that the starts are first solved on (evenly spread over the set) before their end
  /// points are refined on every range: the basins are tens of degrees and metres wide, which a
  /// few dozen ranges show as well as hundreds, and hundreds of starts on hundreds of ranges
  /// held the server for minutes.
  std::size_t coarse_ranges = 60;
  /// Coarse end points refined on every range, the cheapest first (1 cm / 0.06 deg apart at
  /// least): the best minimum and its strongest rivals, which the ambiguity test compares.
  std::size_t refined_starts = 12;
  /// At least this many usable ranges: the covariance is scaled by the reduced chi2, whose own
  /// relative error is sqrt(2 / (n - dof)), about 26% at 30 ranges; fewer gives a guess, not a test.
  std::size_t min_ranges = 30;
  /// Smallest eigenvalue of the information (units m^-2 and rad^-2, after scaling by the reduced
  /// chi2) must reach 1 / 0.1^2: no direction of (x, y, z, yaw) worse than 0.1 m or 0.1 rad
  /// (5.7 deg) at one sigma, so that 3 sigma stays inside the convergence basin of the joint solve
  /// and of loop verification (about half a metre and 20 degrees).
  double min_information_eigenvalue = 100.0;
  /// Two minima are distinct when their squared Mahalanobis distance under the best's covariance
  /// exceeds the chi-square(dof) quantile of this probability: they cannot be one minimum blurred
  /// by noise (nor one minimum reached with LM's stopping tolerance).
  double distinct_probability = 0.999;
  /// The best minimum must beat every distinct one by this much in cost (sum of robust squared
  /// normalised residuals, divided by the reduced chi2 when that exceeds 1 so that understated
  /// variances do not inflate it): 2 ln(1e4), i.e. the second is at most 1e-4 times as likely.
  double min_cost_gap = 18.42;
  /// The median |residual| / sigma at the best minimum at most this. Half the ranges beyond it
  /// is a model that does not fit (a reference robot misplaced, odometry far off), however well
  /// conditioned and unambiguous the minimum: the robust loss would otherwise accept it, having
  /// discounted the ranges that show it. Gaussian residuals have a median of 0.67 sigma.
  double max_median_residual_sigmas = 3.0;
};

struct RangeAlignment {
  bool accepted = false;
  std::string reason;  ///< why it was rejected, empty when accepted
  Eigen::Isometry3d world_T_odom = Eigen::Isometry3d::Identity();
  Eigen::Vector4d xyz_yaw = Eigen::Vector4d::Zero();  ///< m, m, m, rad
  /// Of xyz_yaw, from the robust Gauss-Newton information scaled by max(1, reduced chi2); the z
  /// row and column are zero when z is known. Infinite on the diagonal if singular.
  Eigen::Matrix4d covariance = Eigen::Matrix4d::Zero();
  double min_information_eigenvalue = 0.0;  ///< of the estimated DoF, same scaling
  double residual_rms_m = 0.0;              ///< of |predicted| - measured over the used ranges
  double median_residual_sigmas = 0.0;      ///< median of |predicted - measured| / sigma
  double reduced_chi2 = 0.0;                ///< robust cost / (used ranges - dof)
  double cost = 0.0;                        ///< robust cost of the best minimum
  /// Scaled cost difference to the best distinct second minimum; infinity if none was found.
  double cost_gap = 0.0;
  int distinct_minima = 0;  ///< minima found, counting the best, merged by Mahalanobis distance
  /// The distinct minima other than the best (xyz_yaw), cheapest first, with their cost gaps.
  struct Rival {
    Eigen::Vector4d xyz_yaw = Eigen::Vector4d::Zero();
    double cost_gap = 0.0;
  };
  std::vector<Rival> rivals;
  int starts = 0;
  int unconverged_starts = 0;  ///< stopped at max_iterations: not minima, not in the ambiguity test
  std::size_t ranges_used = 0;
  std::size_t skipped_invalid = 0;       ///< non-finite values, negative range, variance <= 0
  std::size_t skipped_outside_time = 0;  ///< range time outside either trajectory's time span
};

/// Estimates world_T_odom of the peer from the ranges. `reference_world` are the reference robot's
/// poses in the world frame, `peer_odom` the peer's in its odometry frame (both are checked with
/// check_trajectory). Unusable ranges are skipped and counted. `previous`, if given (e.g. the
/// last result as more ranges arrived), is tried as one more start. Throws std::invalid_argument
/// for bad trajectories or options.
RangeAlignment align_from_ranges(const StampedTrajectory& reference_world, const StampedTrajectory& peer_odom,
                                 const std::vector<UwbRange>& ranges, const RangeAlignmentOptions& options = {},
                                 const std::optional<Eigen::Vector4d>& previous = std::nullopt);

/// A range with both ends' body poses at its time already known: the reference robot's in the
/// world, the peer's in its odometry frame. Ranges to several reference robots can then be used
/// together (each with its own arm_reference): one robot alone may leave the peer's frame
/// ill-conditioned where two, seen from different sides, fix it.
struct PosedRange {
  UwbRange range;
  Eigen::Isometry3d reference_world = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d peer_odom = Eigen::Isometry3d::Identity();
};

/// The same estimate from posed ranges (what the trajectory overload builds by interpolation).
/// Ranges or poses with non-finite values are skipped and counted as invalid.
RangeAlignment align_from_ranges(const std::vector<PosedRange>& ranges, const RangeAlignmentOptions& options = {},
                                 const std::optional<Eigen::Vector4d>& previous = std::nullopt);

/// world_T_odom of (x, y, z, yaw): rotation about the world z axis, then translation.
Eigen::Isometry3d planar_yaw_transform(const Eigen::Vector4d& xyz_yaw);

}  // namespace colrio::backend
