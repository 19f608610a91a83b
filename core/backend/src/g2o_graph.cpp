#include "colrio/backend/g2o_graph.hpp"

#include <Eigen/LU>

namespace colrio::backend {

bool is_odometry(const BetweenFactor& f) { return f.to == f.from + 1 || f.from == f.to + 1; }

PoseGraph to_pose_graph(const io::G2oGraph& g2o, bool odometry_known_inlier, std::vector<FactorId>* edge_ids) {
  PoseGraph graph;
  for (const io::G2oVertex& v : g2o.vertices) graph.insert(v.id, v.pose);
  for (const std::uint64_t id : g2o.fixed) graph.fix(id);
  if (edge_ids) edge_ids->clear();
  for (const io::G2oEdge& e : g2o.edges) {
    const BetweenFactor f{e.from, e.to, e.measurement, e.information};
    const FactorId id = graph.add(f, odometry_known_inlier && is_odometry(f));
    if (edge_ids) edge_ids->push_back(id);
  }
  return graph;
}

io::G2oGraph to_g2o(const PoseGraph& graph, bool planar) {
  io::G2oGraph out;
  out.planar = planar;
  for (const auto& [key, pose] : graph.poses()) out.vertices.push_back({key, pose});
  for (const auto& [id, entry] : graph.factors())
    if (const auto* b = std::get_if<BetweenFactor>(&entry.factor))
      out.edges.push_back({b->from, b->to, b->measured, b->information});
  out.fixed.assign(graph.fixed().begin(), graph.fixed().end());
  return out;
}

double se_sync_objective(const PoseGraph& graph, bool planar) {
  double F = 0.0;
  for (const auto& [id, entry] : graph.factors()) {
    const auto* b = std::get_if<BetweenFactor>(&entry.factor);
    if (!b) continue;
    const Eigen::Isometry3d& Xi = graph.pose(b->from);
    const Eigen::Isometry3d& Xj = graph.pose(b->to);
    double kappa, tau;
    if (planar) {
      kappa = b->information(2, 2);
      tau = 2.0 / b->information.block<2, 2>(3, 3).inverse().trace();
    } else {
      kappa = 3.0 / (2.0 * b->information.topLeftCorner<3, 3>().inverse().trace());
      tau = 3.0 / b->information.bottomRightCorner<3, 3>().inverse().trace();
    }
    const Eigen::Matrix3d dR = Xj.linear() - Xi.linear() * b->measured.linear();
    const Eigen::Vector3d dt = Xj.translation() - Xi.translation() - Xi.linear() * b->measured.translation();
    F += entry.weight * (kappa * dR.squaredNorm() + tau * dt.squaredNorm());
  }
  return F;
}

}  // namespace colrio::backend
