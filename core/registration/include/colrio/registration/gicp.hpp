#pragma once
// Generalized ICP (Segal et al.) on SE(3) with Levenberg-Marquardt, intensity-aided
// correspondences and a multithreaded reduction, plus the preprocessing that feeds it.
//
// Typical use (scan-to-scan or scan-to-map, target reused across frames):
//   Gicp gicp(settings);
//   KdTreeTarget target;  gicp.build_target(map_cloud, target);       // once
//   GicpCloud source;     gicp.preprocess(scan, source);              // per frame
//   GicpResult r = gicp.align(target, source, initial_guess);        // per frame
//   if (r.accepted) ... r.pose, r.hessian ...
//
// Acceptance (a failure is reported, not a wrong pose): an aligned pose is accepted when the
// optimiser converged, at least min_inlier_ratio of the source points found a target point
// within max_correspondence_distance d_max, and the inliers' fitness (mean squared point
// distance) is at most max_fitness_ratio * d_max^2. A true alignment of clouds sampled at
// resolution v has inlier distances of order v << d_max and nearly all points overlapping;
// for unrelated clouds either few points find a partner, or the partners are scattered over the
// correspondence ball (uniform in a ball: mean squared distance 3/5 d_max^2). The defaults
// (0.5 and 0.15, i.e. an RMS inlier distance of at most 0.39 d_max) sit between the two cases:
// on data/scans the real pair gives 0.95 and 0.064 m^2, a different real scan 0.52 and 0.33 m^2.
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "colrio/geometry/point_cloud.hpp"
#include "colrio/geometry/so3.hpp"
#include "colrio/lidar/voxel_grid.hpp"
#include "colrio/registration/gicp_factor.hpp"
#include "colrio/registration/kdtree.hpp"
#include "colrio/registration/registration_target.hpp"
#include "colrio/registration/thread_pool.hpp"

namespace colrio::registration {

struct GicpSettings {
  // Preprocessing.
  double voxel_size = 0.2;   ///< metres; <= 0 keeps every point
  double min_range = 0.0;    ///< metres; points nearer than this are dropped
  double max_range = std::numeric_limits<double>::infinity();
  /// Neighbours per point covariance. 10, as small_gicp: on the real pair 20 (with ordered
  /// intensity candidates) took 1.4-1.5x the time and two more passes, for 5 mm closer to
  /// relative.txt and 0.27 deg farther (docs/BENCHMARKS.md, GICP, "10 covariance neighbours").
  int covariance_neighbours = 10;

  // Correspondences.
  double max_correspondence_distance = 1.0;  ///< metres
  bool use_intensity = true;  ///< intensity-aided choice among the nearest neighbours
  int intensity_candidates = 5;
  /// Metres of geometric distance equivalent to the full normalised intensity range in the
  /// combined distance d^2 + (intensity_weight * dI)^2. About one voxel: intensity picks among
  /// neighbours in the same voxel neighbourhood but cannot pull a correspondence across the map.
  double intensity_weight = 0.2;

  // Optimiser (Levenberg-Marquardt on SE(3)).
  int max_iterations = 30;  ///< passes (correspondence search + linearisation), rejected steps included
  double rotation_epsilon = 0.1 * 3.14159265358979323846 / 180.0;  ///< rad, step size to stop at
  double translation_epsilon = 1e-3;                               ///< metres
  double initial_lambda = 1e-4;
  int max_lambda_trials = 10;  ///< rejected steps in a row that mean "at the minimum"

  // Acceptance.
  double min_inlier_ratio = 0.5;
  double max_fitness_ratio = 0.15;

  int num_threads = 2;
};

struct GicpResult {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  ///< T_target_source
  /// Gauss-Newton Hessian sum J^T W J at the returned pose (or within the convergence epsilons
  /// of it: the last step below them is taken without a new linearisation), right perturbation
  /// pose * Exp(delta), delta = (rotation, translation). Its inverse is the pose covariance up to
  /// the scale of the (unit in-plane variance) point covariances; its small eigenvalues show the
  /// poorly constrained directions.
  geometry::Matrix6d hessian = geometry::Matrix6d::Zero();
  int iterations = 0;         ///< passes over the source (see GicpSettings::max_iterations)
  std::size_t num_inliers = 0;
  double inlier_ratio = 0.0;  ///< num_inliers / source size
  double fitness = 0.0;       ///< mean squared distance of the inliers' residuals, m^2
  double error = 0.0;         ///< sum of squared Mahalanobis distances
  bool converged = false;     ///< steps fell below the epsilons before max_iterations
  bool accepted = false;      ///< converged and passed the acceptance thresholds
  std::string failure;        ///< why not accepted; empty if accepted
};

/// Owns its thread pool and reusable buffers: one Gicp per stream of frames, one call at a time.
class Gicp {
 public:
  explicit Gicp(const GicpSettings& settings = {});

  const GicpSettings& settings() const { return settings_; }
  /// The worker threads, for callers that parallelise their own preprocessing (e.g. a local map).
  ThreadPool& thread_pool() { return pool_; }

  /// Range crop, voxel downsampling, covariances and normalised intensity of a raw scan.
  /// `out`'s storage is reused. Throws std::invalid_argument on inconsistent channels.
  void preprocess(const geometry::PointCloud& raw, GicpCloud& out);

  /// Covariances of `cloud.points` (already downsampled) in place.
  void compute_covariances(GicpCloud& cloud);

  /// preprocess() into the target and build its search tree.
  void build_target(const geometry::PointCloud& raw, KdTreeTarget& target);

  /// Aligns `source` to `target` starting from `initial` (T_target_source).
  GicpResult align(const RegistrationTarget& target, const GicpCloud& source,
                   const Eigen::Isometry3d& initial);

  /// The Hessian of the last align() split by the target points' labels: element l sums the
  /// correspondences whose target point has label l (target_labels[j] for target point j, in
  /// 0..labels-1). Same correspondences and linearisation pose as GicpResult::hessian, so the
  /// shares add up to it. Call with the target and source of that align(); throws
  /// std::invalid_argument on mismatched sizes or a label out of range.
  std::vector<geometry::Matrix6d> hessian_by_label(const RegistrationTarget& target, const GicpCloud& source,
                                                   const std::vector<int>& target_labels, int labels) const;

 private:
  // One pass over the source at `pose`: new correspondences (into the spare buffers), the
  // linear system there, and the error at `pose` of the current correspondences, which is what
  // Levenberg-Marquardt compares to accept a step (so no separate evaluation pass is needed).
  struct Pass {
    LinearSystem system;
    double previous_error = 0.0;
    void add(const Pass& o) {
      system.add(o.system);
      previous_error += o.previous_error;
    }
  };
  // Per-source-point search state; two sets, the current one and the one a pass writes.
  struct Correspondences {
    std::vector<int> target;      // chosen target index, -1 if none
    std::vector<int> candidates;  // the k nearest target points, k per source point
    std::vector<int> counts;      // how many candidates were found
  };
  Pass pass(const RegistrationTarget& target, const GicpCloud& source, const Eigen::Isometry3d& pose,
            bool with_intensity, bool have_current);

  GicpSettings settings_;
  ThreadPool pool_;
  lidar::VoxelGrid voxel_grid_;
  KdTree source_tree_;
  geometry::PointCloud cropped_, downsampled_;
  std::vector<float> intensity_scratch_;
  Correspondences current_, next_;
  Eigen::Isometry3d linearised_at_ = Eigen::Isometry3d::Identity();  // pose of current_'s linearisation
  std::vector<Pass> partial_passes_;
};

}  // namespace colrio::registration
