#pragma once
// What GICP aligns against: points with covariances (and optionally normalised intensity) plus a
// nearest-neighbour search over them. A target is built once and reused for every frame aligned
// against it, so its covariances are computed once. KdTreeTarget is the static kind (a scan or a
// fixed map); an incrementally updated local map (e.g. a voxel hash of points with covariances)
// implements the same interface for scan-to-map odometry.
#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "colrio/registration/kdtree.hpp"

namespace colrio::registration {

/// A cloud ready for GICP: downsampled points, their covariances and, if the sensor gives it,
/// intensity normalised to [0, 1] (see normalise_intensity).
struct GicpCloud {
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Matrix3d> covariances;
  std::vector<float> intensity;  ///< empty if absent

  std::size_t size() const { return points.size(); }
  bool empty() const { return points.empty(); }
  bool has_intensity() const { return !intensity.empty(); }
};

/// Intensity divided by its 99th percentile and clipped to [0, 1]: a few specular returns do not
/// squash the rest, and the scale is the sensor's whatever its units. `scratch` is reused storage.
void normalise_intensity(const std::vector<float>& raw, std::vector<float>& normalised,
                         std::vector<float>& scratch);

class RegistrationTarget {
 public:
  virtual ~RegistrationTarget() = default;
  /// Points, covariances and intensities; the search results index into these.
  virtual const GicpCloud& cloud() const = 0;
  /// Up to k nearest points within max_sq_dist, in no particular order (as KdTree::knn_unordered):
  /// the intensity stage ranks them by its own combined distance.
  virtual int knn(const Eigen::Vector3f& query, int k, float max_sq_dist, int* indices,
                  float* sq_dists) const = 0;
  virtual bool nearest(const Eigen::Vector3f& query, float max_sq_dist, int* index,
                       float* sq_dist) const = 0;
};

/// A static target: the cloud and a kd-tree over its points.
class KdTreeTarget final : public RegistrationTarget {
 public:
  KdTreeTarget() = default;
  /// Takes a cloud with covariances already computed (e.g. by Gicp::preprocess).
  explicit KdTreeTarget(GicpCloud cloud) { reset(std::move(cloud)); }
  void reset(GicpCloud cloud);
  /// Builds the kd-tree over the points already in cloud(), e.g. after Gicp::preprocess filled them.
  void rebuild_tree() { tree_.build(cloud_.points); }

  const GicpCloud& cloud() const override { return cloud_; }
  GicpCloud& mutable_cloud() { return cloud_; }
  const KdTree& tree() const { return tree_; }

  int knn(const Eigen::Vector3f& query, int k, float max_sq_dist, int* indices,
          float* sq_dists) const override {
    return tree_.knn_unordered(query, k, indices, sq_dists, max_sq_dist);
  }
  bool nearest(const Eigen::Vector3f& query, float max_sq_dist, int* index,
               float* sq_dist) const override {
    return tree_.nearest(query, max_sq_dist, index, sq_dist);
  }

 private:
  GicpCloud cloud_;
  KdTree tree_;
};

}  // namespace colrio::registration
