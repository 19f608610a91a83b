#pragma once
// Loop verification on the server: is a Scan Context candidate a real loop, and if so, what is
// the relative pose and how well is it known?
//
// The query keyframe's cloud is aligned by GICP against a submap around the candidate (the
// candidate's cloud plus its neighbouring keyframes' clouds placed with their current pose
// estimates in the candidate's frame), starting from the descriptor's yaw. The alignment runs
// coarse to fine (correspondence distances `stages`, largest first; a stage that already misses
// the overlap threshold ends it). The tests, in this order, on the last stage:
//   1. converged (GICP's own test);
//   2. overlap: at least `min_inlier_ratio` of the query points have a submap point within the
//      stage's correspondence distance;
//   3. observability: the horizontal translation information (the GICP Hessian with the
//      rotation and the height marginalised out) must constrain its weakest direction at least
//      `min_translation_ratio` times as well as its strongest. The height is left out because the
//      ground always pins it: measured against it, open ground with a few trees looked as weak as
//      a tunnel. In a straight tunnel or corridor only the few surfaces
//      facing along the axis (ribs, doors, the far end) constrain the axial position, so the
//      ratio is small; such a loop cannot fix the position along the axis, and it is exactly
//      there that repeated segments make place recognition alias (the aligned pose "agrees"
//      whichever segment it is in). Rejected as Degenerate, whatever the start: it is tested
//      before the fitness, because it is a property of the place, not of the alignment.
//   4. fitness: mean squared inlier distance at most `max_fitness` m^2;
//   5. free space: few points of either keyframe lie where the other's sensor saw through
//      (catches aliases with a good local fit, e.g. a mirrored corner; see the setting).
// Several starts (yaw variants) are ranked cheaply and the best are refined while the failures
// are start-dependent (not converged, low overlap, high fitness, free-space conflict);
// Degenerate ends the search.
//
// Covariance: GICP's Hessian H = sum J^T W J is built with normalised point covariances (unit
// in-plane variance, registration::kPlaneEpsilon along the normal), so it is an information
// matrix only up to scale. Point-noise model: the residual of a correspondence is dominated by
// its normal component, whose real variance is 2 sigma_n^2 (both points noisy by sigma_n along
// the normal) where the model assumes 2 kPlaneEpsilon; the model covariances must be multiplied
// by k = sigma_n^2 / kPlaneEpsilon, so information = H / k. sigma_n is the larger of the prior
// `point_sigma` and the residual estimate sqrt(kPlaneEpsilon * error / inliers) (the mean
// normalised squared residual is about sigma_n^2 / kPlaneEpsilon): a poor fit never gets the
// prior's confidence. Points are treated as independent, so the information is optimistic for
// dense clouds (neighbouring points share surface errors); robust back-end weighting still applies.
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "colrio/geometry/point_cloud.hpp"
#include "colrio/geometry/so3.hpp"
#include "colrio/registration/gicp.hpp"

namespace colrio::backend {

struct LoopVerifierSettings {
  /// Metres. Query and submap are voxelised at this size (again, if the robot already did): equal
  /// densities keep the fitness comparable between places. A robot's cloud at a coarser voxel
  /// (robot_node's scan_voxel, 0.5 m by default) passes nearly unchanged; a finer one is evened out.
  double voxel_size = 0.25;
  /// Correspondence distances of the coarse-to-fine stages, metres, decreasing. 2 m captures a
  /// 1 m / 10 degree start error for the ground and walls within about 6 m, which pull the rest
  /// in; 0.5 m, the last, is twice the voxel size, so a true alignment has almost every
  /// overlapping point inside it and a wrong one does not.
  std::vector<double> stages{2.0, 1.0, 0.5};
  /// Fraction of query points with a submap partner within the final distance. The submap covers
  /// the candidate's neighbourhood, so a true revisit overlaps almost entirely: 0.90-0.99 for
  /// campus revisits 1 m apart, 0.96-0.99 in the tunnel. Two streets 60 m apart that share only
  /// a ground plane and some facades reach 0.20-0.46 within 0.5 m (up to 0.67 within 2 m, where
  /// the coarse stage already stops them). 0.7 sits between.
  double min_inlier_ratio = 0.7;
  /// m^2, mean squared inlier distance (final stage, point to point). Two sparse 16-beam sweeps
  /// of the same place do not sample the same surface points (rings lie metres apart on the
  /// ground), so even a perfect alignment has in-plane gaps: true loops of ground robots measure
  /// 0.009-0.031 m^2 (RMS 0.1-0.18 m), and drones, which see the ground only far out where the
  /// rings are sparsest, 0.038-0.059 (drone revisits at up to 6 m of height change). 0.07
  /// (RMS 0.26 m) leaves a margin above that and stays below a uniform spread over the 0.5 m
  /// ball (0.15 m^2); wrong drone poses that got through the overlap test measured 0.16-0.25.
  /// The overlap test does most of the separating.
  double max_fitness = 0.07;
  /// Smallest over largest eigenvalue of the marginal horizontal translation information
  /// (rotation and height marginalised out, so a lever-arm coupling cannot hide a weak
  /// direction), in the candidate's body frame. Measured (LoopVerifier tests): in a ribbed tunnel
  /// aliases along the axis 0.008-0.024 (ribs are the only surfaces facing along it), true loops
  /// there 0.24-0.66, street revisits 0.69, crossings on open ground with trees 0.66-0.72 (0.05-0.10 with
  /// the height kept in: the ground outweighed the trees). 0.15 sits between: a weakest
  /// direction with less than 15% of the strongest's information is one a repeated structure
  /// can fool.
  double min_translation_ratio = 0.15;
  /// Free-space consistency (after the tests above): an aligned point of one cloud that lies
  /// more than `free_space_margin` in front of everything the other keyframe's sensor saw around
  /// its direction (every return within 2 degrees of it, above and below it, went further) is a
  /// conflict: one robot saw a surface where the other saw through. Both directions are counted,
  /// over the points that have returns around them on both sides in elevation (a point beyond the
  /// edge of the other sensor's vertical field of view was not looked at, not seen through: drones
  /// at different heights see much of each other's ground there). A true alignment of a static
  /// scene has almost none (measured 0-0.3%: street revisits and tunnel corner revisits; 0-1.5%
  /// on drone revisits across heights); an alias whose local overlap looks fine puts walls into openings
  /// (a tunnel's corner chamber seen from one leg aligned into the other: 89-91%
  /// inliers, a well-conditioned Hessian, but 1.8-4.4% conflicts, measured before points were
  /// required to have returns on both sides; the tunnel tests still reject every alias).
  /// Moving objects also conflict: on real data with traffic this threshold needs data of its own.
  double max_free_space_conflicts = 0.01;
  /// Metres: more than the final correspondence distance plus a voxel, so surface noise, voxel
  /// centroids and the 1-degree bins never count.
  double free_space_margin = 1.0;
  /// The LiDAR's origin in the body frame (body_T_lidar's translation, the same for every robot
  /// of the swarm): the rays of the free-space test start there, not at the body origin.
  Eigen::Vector3d sensor_origin = Eigen::Vector3d::Zero();
  /// Metres, prior point noise sigma_n along the surface normal: the simulated VLP-16's range
  /// noise (0.03 m) plus the spread of voxel centroids on curved and edge surfaces.
  double point_sigma = 0.05;
  /// Query points (after voxelisation) below which verification is refused as BadInput: a few
  /// hundred points always fit somewhere, and neither their inlier ratio nor their Hessian means
  /// anything. A keyframe of a 16-beam LiDAR has several thousand.
  std::size_t min_query_points = 200;
  /// Extra yaw starts (radians, added to the initial yaw): one Scan Context sector (6 degrees)
  /// each side, and a half turn (a column shift off by 180 degrees in a symmetric street). All
  /// starts are ranked by their overlap at the start (one nearest-neighbour pass each, cheap);
  /// the best `max_refined_starts` are refined by GICP in that order, the next only if the
  /// previous failed for a start-dependent reason.
  std::vector<double> extra_yaw_starts{0.10472, -0.10472, 3.14159265358979323846};
  int max_refined_starts = 2;
  /// GICP passes allowed in each coarse stage (the last stage has gicp.max_iterations). A true
  /// loop needs 2-5 per stage; a wrong place would creep along for all of them.
  int coarse_max_iterations = 15;
  /// GICP settings for every stage; voxel_size, the range crop and max_correspondence_distance
  /// are set per stage (and looser epsilons for the coarse ones), and GICP's own acceptance
  /// thresholds are not used. Intensity is off: the keyframe clouds travel without it.
  registration::GicpSettings gicp = default_gicp();

  static registration::GicpSettings default_gicp() {
    registration::GicpSettings s;
    s.use_intensity = false;
    s.max_iterations = 40;
    s.covariance_neighbours = 20;  // the loop figures in docs/BENCHMARKS.md were measured with 20
    return s;
  }
  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

/// One neighbouring keyframe's cloud (its body frame) and its pose in the candidate's frame.
struct SubmapCloud {
  const geometry::PointCloud* cloud = nullptr;  ///< not owned
  Eigen::Isometry3d candidate_T_cloud = Eigen::Isometry3d::Identity();
};

/// The aligned-against side: candidate plus neighbours, voxelised, with covariances and a kd-tree.
/// Built once per candidate and reusable for every query verified against it.
struct LoopSubmap {
  registration::KdTreeTarget target;
  /// The candidate's own points (voxelised, its frame) and its nearest range per 1 x 1 degree
  /// direction bin seen from the sensor (0 = no return), for the free-space test.
  std::vector<Eigen::Vector3f> candidate_points;
  std::vector<float> candidate_ranges;
  std::size_t dropped_points = 0;  ///< non-finite input points skipped
};

enum class LoopDecision {
  Accepted,
  BadInput,      ///< empty cloud, no finite points, non-finite yaw or pose
  NotConverged,  ///< GICP did not converge or found too few correspondences
  LowOverlap,    ///< inlier ratio below min_inlier_ratio
  Degenerate,    ///< translation weakly constrained along one direction (tunnel, corridor)
  HighFitness,   ///< mean squared inlier distance above max_fitness
  FreeSpaceConflict,  ///< one keyframe has surfaces where the other saw through
};
const char* to_string(LoopDecision decision);

struct LoopVerification {
  LoopDecision decision = LoopDecision::BadInput;
  std::string reason;  ///< human-readable detail, with the figures; empty if accepted
  bool accepted() const { return decision == LoopDecision::Accepted; }

  /// candidate_T_query: p_candidate = T p_query. Meaningful when accepted (otherwise the last
  /// alignment's pose, for diagnostics).
  Eigen::Isometry3d candidate_T_query = Eigen::Isometry3d::Identity();
  /// Information and covariance of candidate_T_query in metres and radians, tangent ordered
  /// (rotation, translation), perturbation T * (Exp(d_rot), d_trans): the convention of
  /// BetweenFactor with from = candidate, to = query, measured = candidate_T_query.
  geometry::Matrix6d information = geometry::Matrix6d::Zero();
  geometry::Matrix6d covariance = geometry::Matrix6d::Zero();

  // Diagnostics of the final stage of the chosen start.
  double inlier_ratio = 0.0;
  double fitness = 0.0;              ///< m^2
  double free_space_conflicts = 0.0;  ///< fraction of tested points, both directions
  double point_sigma = 0.0;          ///< m, the sigma_n used for the scale
  double translation_ratio = 0.0;    ///< smallest / largest marginal horizontal translation eigenvalue
  Eigen::Vector3d weakest_direction = Eigen::Vector3d::Zero();  ///< unit, horizontal, candidate frame
  int starts_tried = 0;
  int iterations = 0;                ///< GICP passes over all stages and starts
};

/// Owns one Gicp (thread pool and buffers) per stage: one call at a time per verifier.
class LoopVerifier {
 public:
  /// Throws std::invalid_argument on bad settings.
  explicit LoopVerifier(const LoopVerifierSettings& settings = {});

  const LoopVerifierSettings& settings() const { return settings_; }

  /// The submap from the candidate's cloud (its own frame) and its neighbours. Non-finite points
  /// are skipped and counted. Throws std::invalid_argument on a null cloud pointer or a
  /// non-finite pose; an all-empty submap is returned empty (verify() then rejects as BadInput).
  LoopSubmap build_submap(const geometry::PointCloud& candidate, const std::vector<SubmapCloud>& neighbours);

  /// Verifies a loop from the query's cloud (its body frame) against `submap`, starting from
  /// candidate_T_query = (Rz(yaw), (0, lateral_offset, 0)): PlaceCandidate::yaw and
  /// lateral_offset. Never throws on bad data: it is reported as BadInput.
  LoopVerification verify(const geometry::PointCloud& query, const LoopSubmap& submap, double yaw,
                          double lateral_offset = 0.0);
  /// The same from any initial candidate_T_query (extra starts vary its yaw about z). `seeded`:
  /// the start is known from elsewhere (UWB ranges) to well within an alias, so no other yaw is
  /// tried, and a loop weak along one horizontal direction (a straight tunnel) is accepted as
  /// long as it passes the other tests: translation_ratio and weakest_direction tell the caller
  /// which direction to leave to the ranges.
  LoopVerification verify(const geometry::PointCloud& query, const LoopSubmap& submap,
                          const Eigen::Isometry3d& initial, bool seeded = false);

 private:
  /// GICP through the stages from one start, then the tests.
  LoopVerification attempt(const Eigen::Isometry3d& start, const registration::GicpCloud& source,
                           const LoopSubmap& submap, const std::vector<float>& query_ranges, bool seeded);
  /// The tests in order (convergence, overlap, degeneracy, fitness, free space): v's decision.
  void decide(LoopVerification& v, const registration::GicpResult& r, double distance, bool lost, bool seeded,
              const registration::GicpCloud& source, const LoopSubmap& submap,
              const std::vector<float>& query_ranges) const;
  /// The given start and its yaw variants, by their overlap at the start, the best max_refined_starts.
  std::vector<Eigen::Isometry3d> ranked_starts(const Eigen::Isometry3d& initial, const registration::GicpCloud& source,
                                               const LoopSubmap& submap, bool seeded) const;

  LoopVerifierSettings settings_;
  std::vector<std::unique_ptr<registration::Gicp>> stages_;  // one per correspondence distance
};

}  // namespace colrio::backend
