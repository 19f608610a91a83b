#pragma once
// Chordal initialisation for batch pose graphs (Carlone et al., "Initialization techniques for 3D
// SLAM", ICRA 2015): rotations from the chordal relaxation min sum w ||R_j - R_i Z_ij||_F^2, solved
// as one sparse linear system whose three right-hand sides are the rows of the rotations, projected
// back to SO(3); then translations from the linear least-squares problem the between errors become
// once rotations are fixed.
#include <map>
#include <memory>

#include "colrio/backend/pose_graph.hpp"

namespace colrio::backend {

/// Overwrites every pose that between factors of positive weight connect to the gauge pose (the
/// smallest fixed key, or the smallest key if none is fixed), which keeps its current value.
/// Each factor's chordal weight is its GNC weight times an isotropic strength of its information.
/// Prior and range factors are not used. Throws std::runtime_error if a pose is not connected.
void chordal_initialization(PoseGraph& graph);

/// The rotation step alone (same weights and gauge), without touching the graph, solved repeatedly
/// as weights change (GNC on rotations, test/bench/rotation_prefilter): the sparsity pattern is that of
/// every between factor present at construction, whatever its weight, so the symbolic analysis of
/// the sparse factorisation is done once. The graph's poses and factors must not change in between.
class ChordalRotations {
 public:
  explicit ChordalRotations(const PoseGraph& graph);
  ~ChordalRotations();
  std::map<Key, Eigen::Matrix3d> solve(const PoseGraph& graph);

 private:
  struct Cache;
  std::unique_ptr<Cache> cache_;
};

}  // namespace colrio::backend
