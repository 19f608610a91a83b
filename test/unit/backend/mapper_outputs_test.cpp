// The graph's loops and ranges as a viewer draws them (mapper_outputs.hpp, graph_edges).
#include <gtest/gtest.h>

#include "colrio/backend/mapper_outputs.hpp"

namespace colrio::backend {
namespace {

Eigen::Isometry3d at(double x, double y) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(x, y, 0.0);
  return T;
}

TEST(GraphEdges, LoopsAndRangesOfAlignedTrajectoriesOnlyAndNeverTheOdometry) {
  TrajectoryBook book;
  PoseGraph graph;
  Trajectory& a = book.open(0, 1);  // the world's trajectory: aligned from the start
  Trajectory& b = book.open(1, 1);
  Trajectory& c = book.open(2, 1);  // never aligned
  for (Trajectory* t : {&a, &b, &c}) {
    for (std::uint32_t i = 0; i < 3; ++i) {
      t->append(i, i, at(i, t->robot));
      graph.insert(t->key_at(i), at(i, 10.0 * t->robot));
    }
  }
  b.aligned = true;
  a.odometry_factors.push_back(graph.add(BetweenFactor{a.key_at(0), a.key_at(1), at(1, 0)}, true));
  graph.add(BetweenFactor{a.key_at(0), a.key_at(2), at(2, 0)}, true);            // intra-robot loop
  const FactorId inter = graph.add(BetweenFactor{a.key_at(1), b.key_at(1), at(0, 10)});
  graph.set_weight(inter, 0.5);
  const FactorId rejected = graph.add(BetweenFactor{a.key_at(2), b.key_at(2), at(0, 10)});
  graph.set_weight(rejected, 0.0);
  graph.add(BetweenFactor{b.key_at(0), c.key_at(0), at(0, 10)});                  // to an unaligned robot
  graph.add(RangeFactor{a.key_at(2), b.key_at(0), 10.0, 0.01, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0, 2), std::nullopt});
  graph.add(RangeFactor{a.key_at(0), c.key_at(0), 20.0, 0.01, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), std::nullopt});

  const std::vector<GraphEdge> edges = graph_edges(graph, book);
  ASSERT_EQ(edges.size(), 3u);
  EXPECT_EQ(edges[0].kind, GraphEdge::Kind::kIntraLoop);
  EXPECT_TRUE(edges[0].from.isApprox(Eigen::Vector3d(0, 0, 0)));
  EXPECT_TRUE(edges[0].to.isApprox(Eigen::Vector3d(2, 0, 0)));
  EXPECT_EQ(edges[1].kind, GraphEdge::Kind::kInterLoop);
  EXPECT_TRUE(edges[1].to.isApprox(Eigen::Vector3d(1, 10, 0)));
  EXPECT_DOUBLE_EQ(edges[1].weight, 0.5);
  EXPECT_EQ(edges[2].kind, GraphEdge::Kind::kRange);
  EXPECT_TRUE(edges[2].from.isApprox(Eigen::Vector3d(2, 0, 1)));  // the antennas, not the bodies
  EXPECT_TRUE(edges[2].to.isApprox(Eigen::Vector3d(0, 10, 2)));
}

}  // namespace
}  // namespace colrio::backend
