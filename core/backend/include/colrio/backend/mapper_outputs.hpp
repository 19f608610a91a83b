#pragma once
// What the back end writes: the final graph as g2o, its range factors as CSV, the merged map, and
// the graph's loop and range edges for a viewer.
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "colrio/backend/pose_graph.hpp"
#include "colrio/backend/trajectory_book.hpp"
#include "colrio/geometry/point_cloud.hpp"

namespace colrio::backend {

/// The graph's poses by key, every between factor of positive weight, and the fixed poses (range
/// factors and priors have no g2o record).
void write_graph_g2o(const std::string& path, const PoseGraph& graph);
/// One line per range factor: robot and keyframe index of both ends, measured distance, lever
/// arms, residual at the current estimate, GNC weight and the pair's bias.
void write_range_factors_csv(const std::string& path, const PoseGraph& graph, const TrajectoryBook& book,
                             const std::vector<FactorId>& range_factors);
/// The clouds of the aligned keyframes that have them, in the world frame, merged on a voxel
/// grid of `voxel` metres.
geometry::PointCloud merged_map(const PoseGraph& graph, const TrajectoryBook& book, double voxel);

/// A loop or range factor drawn as a segment in the world frame: between the keyframe positions
/// of a loop, between the two antennas (body poses times lever arms) of a range.
struct GraphEdge {
  enum class Kind : std::uint8_t { kIntraLoop, kInterLoop, kRange };
  Kind kind = Kind::kIntraLoop;
  Eigen::Vector3d from = Eigen::Vector3d::Zero(), to = Eigen::Vector3d::Zero();
  double weight = 1.0;  ///< GNC weight, in (0, 1]
};
/// Every loop (a between factor that is not a trajectory's odometry) and range factor of positive
/// weight whose ends are both in aligned trajectories; the rest have no place in the world frame.
std::vector<GraphEdge> graph_edges(const PoseGraph& graph, const TrajectoryBook& book);

}  // namespace colrio::backend
