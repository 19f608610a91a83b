#include "colrio/backend/mapper_outputs.hpp"

#include <fstream>
#include <stdexcept>
#include <unordered_set>

#include "colrio/io/g2o.hpp"
#include "colrio/lidar/voxel_grid.hpp"

namespace colrio::backend {

void write_graph_g2o(const std::string& path, const PoseGraph& graph) {
  io::G2oGraph g;
  for (const auto& [key, pose] : graph.poses()) g.vertices.push_back({key, pose});
  for (const auto& [id, entry] : graph.factors()) {
    if (entry.weight <= 0.0) continue;  // rejected outliers are not part of the result
    if (const auto* b = std::get_if<BetweenFactor>(&entry.factor))
      g.edges.push_back({b->from, b->to, b->measured, b->information});
  }
  g.fixed.assign(graph.fixed().begin(), graph.fixed().end());
  io::write_g2o(path, g);
}

void write_range_factors_csv(const std::string& path, const PoseGraph& graph, const TrajectoryBook& book,
                             const std::vector<FactorId>& range_factors) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error("cannot write '" + path + "'");
  out << "from_robot,from_index,to_robot,to_index,distance,arm_from_x,arm_from_y,arm_from_z,arm_to_x,arm_to_y,arm_to_z,"
         "residual,weight,bias\n";
  for (const FactorId id : range_factors) {
    const auto& f = std::get<RangeFactor>(graph.factor(id));
    const double bias = f.bias ? graph.scalar(*f.bias) : 0.0;
    out << book.of(f.from).robot << ',' << index_of_key(f.from) << ',' << book.of(f.to).robot << ','
        << index_of_key(f.to) << ',' << f.range << ',' << f.arm_from.x() << ',' << f.arm_from.y() << ','
        << f.arm_from.z() << ',' << f.arm_to.x() << ',' << f.arm_to.y() << ',' << f.arm_to.z() << ','
        << f.error(graph.pose(f.from), graph.pose(f.to), bias) << ',' << graph.weight(id) << ',' << bias << '\n';
  }
}

geometry::PointCloud merged_map(const PoseGraph& graph, const TrajectoryBook& book, double voxel) {
  // One keyframe at a time into the grid: the mission's points are never held at once (every
  // keyframe's would be tens of MB, which the allocator then keeps).
  lidar::VoxelGrid grid(voxel);
  geometry::PointCloud c;
  for (const auto& t : book) {
    if (!t->aligned) continue;
    for (std::size_t i = 0; i < t->indices.size(); ++i) {
      if (!t->has_cloud(i)) continue;
      const Eigen::Isometry3f T = graph.pose(t->key_at(i)).cast<float>();
      c = t->cloud(i);
      c.time.clear();
      c.ring.clear();
      for (auto& p : c.xyz) p = T * p;
      grid.add(c);
    }
  }
  geometry::PointCloud map;
  grid.result(map);
  return map;
}

std::vector<GraphEdge> graph_edges(const PoseGraph& graph, const TrajectoryBook& book) {
  std::unordered_set<FactorId> odometry;
  for (const auto& t : book) odometry.insert(t->odometry_factors.begin(), t->odometry_factors.end());
  std::vector<GraphEdge> edges;
  for (const auto& [id, entry] : graph.factors()) {
    if (entry.weight <= 0.0) continue;
    if (const auto* b = std::get_if<BetweenFactor>(&entry.factor)) {
      if (odometry.count(id) || !book.of(b->from).aligned || !book.of(b->to).aligned) continue;
      const bool inter = trajectory_of_key(b->from) != trajectory_of_key(b->to);  // as MapperCounters counts them
      edges.push_back({inter ? GraphEdge::Kind::kInterLoop : GraphEdge::Kind::kIntraLoop,
                       graph.pose(b->from).translation(), graph.pose(b->to).translation(), entry.weight});
    } else if (const auto* r = std::get_if<RangeFactor>(&entry.factor)) {
      if (!book.of(r->from).aligned || !book.of(r->to).aligned) continue;
      edges.push_back({GraphEdge::Kind::kRange, graph.pose(r->from) * r->arm_from, graph.pose(r->to) * r->arm_to,
                       entry.weight});
    }
  }
  return edges;
}

}  // namespace colrio::backend
