#include "colrio/backend/chordal_initialization.hpp"

#include <memory>
#include <stdexcept>
#include <string>
#include <unordered_map>

#include <Eigen/CholmodSupport>

#include "colrio/geometry/so3.hpp"

namespace colrio::backend {
namespace {

struct Edge {
  std::size_t i, j;  // dense indices; the gauge pose has index `gauge`
  const BetweenFactor* factor;
  double weight;
  FactorId id;
};

// Builds the normal equations of a 3x3-block linear least-squares problem over the non-gauge poses.
class BlockNormalEquations {
 public:
  BlockNormalEquations(std::size_t poses, std::size_t gauge, int rhs_columns, std::size_t edges)
      : gauge_(gauge), b_(Eigen::MatrixXd::Zero(3 * (poses - 1), rhs_columns)) {
    triplets_.reserve(4 * 9 * edges);
  }

  std::size_t row(std::size_t pose) const { return 3 * (pose < gauge_ ? pose : pose - 1); }
  bool is_gauge(std::size_t pose) const { return pose == gauge_; }

  void add_block(std::size_t a, std::size_t b, const Eigen::Matrix3d& m) {
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) triplets_.emplace_back(row(a) + r, row(b) + c, m(r, c));
  }
  Eigen::Ref<Eigen::MatrixXd> rhs(std::size_t pose) { return b_.middleRows(row(pose), 3); }

  // Supernodal: random loop closures (GNC's outliers) make the factor nearly dense, where a
  // simplicial factorisation is many times slower.
  using Solver = Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>>;
  /// With `analysed`, the solver's symbolic analysis is reused (same sparsity pattern every call).
  Eigen::MatrixXd solve(const char* what, Solver* reuse = nullptr, bool analysed = false) {
    Eigen::SparseMatrix<double> H(b_.rows(), b_.rows());
    H.setFromTriplets(triplets_.begin(), triplets_.end());
    Solver local;
    Solver& solver = reuse ? *reuse : local;
    if (!analysed) solver.analyzePattern(H);
    solver.factorize(H);
    if (solver.info() != Eigen::Success)
      throw std::runtime_error(std::string("chordal_initialization: ") + what +
                               " system is singular (is every pose connected to the gauge pose?)");
    return solver.solve(b_);
  }

 private:
  std::size_t gauge_;
  std::vector<Eigen::Triplet<double>> triplets_;
  Eigen::MatrixXd b_;
};

}  // namespace

namespace {

struct Indexed {
  std::vector<Key> keys;
  std::unordered_map<Key, std::size_t> index;
  std::size_t gauge = 0;
  std::vector<Edge> edges;
};

Indexed index_graph(const PoseGraph& graph, bool include_zero_weights = false) {
  Indexed g;
  for (const auto& [key, pose] : graph.poses()) {
    g.index.emplace(key, g.keys.size());
    g.keys.push_back(key);
  }
  g.gauge = g.index.at(graph.fixed().empty() ? g.keys.front() : *graph.fixed().begin());
  for (const auto& [id, entry] : graph.factors()) {
    const auto* b = std::get_if<BetweenFactor>(&entry.factor);
    if (!b || (entry.weight <= 0.0 && !include_zero_weights)) continue;
    g.edges.push_back({g.index.at(b->from), g.index.at(b->to), b, entry.weight, id});
  }
  return g;
}

// Rotations. Row k of R_j equals row k of R_i times Z: as columns, r_j = Z^T r_i. The three rows
// share one system matrix; column k of the solution stacks row k of every rotation.
std::vector<Eigen::Matrix3d> solve_rotations(const PoseGraph& graph, const Indexed& g,
                                             BlockNormalEquations::Solver* reuse = nullptr, bool analysed = false) {
  const Eigen::Matrix3d R_gauge = graph.pose(g.keys[g.gauge]).linear();
  BlockNormalEquations rot(g.keys.size(), g.gauge, 3, g.edges.size());
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  for (const Edge& e : g.edges) {
    const Eigen::Matrix3d Z = e.factor->measured.linear();
    // Isotropic rotation strength of the information, as SE-Sync's kappa (up to a common factor).
    const double w = e.weight / e.factor->information.topLeftCorner<3, 3>().inverse().trace();
    const bool gi = rot.is_gauge(e.i), gj = rot.is_gauge(e.j);
    // residual r_j - Z^T r_i: J_i = -Z^T, J_j = I.
    if (!gi) rot.add_block(e.i, e.i, w * I);
    if (!gj) rot.add_block(e.j, e.j, w * I);
    if (!gi && !gj) {
      rot.add_block(e.i, e.j, -w * Z);
      rot.add_block(e.j, e.i, -w * Z.transpose());
    }
    if (gi && !gj) rot.rhs(e.j) += w * Z.transpose() * R_gauge.transpose();
    if (gj && !gi) rot.rhs(e.i) += w * Z * R_gauge.transpose();
  }
  const Eigen::MatrixXd rows = rot.solve("rotation", reuse, analysed);
  std::vector<Eigen::Matrix3d> R(g.keys.size());
  for (std::size_t p = 0; p < g.keys.size(); ++p)
    R[p] = rot.is_gauge(p) ? R_gauge : geometry::nearest_rotation(rows.middleRows(rot.row(p), 3).transpose());
  return R;
}

}  // namespace

struct ChordalRotations::Cache {
  Indexed graph;
  BlockNormalEquations::Solver solver;
  bool analysed = false;
};

ChordalRotations::ChordalRotations(const PoseGraph& graph) : cache_(std::make_unique<Cache>()) {
  cache_->graph = index_graph(graph, true);
}
ChordalRotations::~ChordalRotations() = default;

std::map<Key, Eigen::Matrix3d> ChordalRotations::solve(const PoseGraph& graph) {
  Indexed& g = cache_->graph;
  for (Edge& e : g.edges) {
    e.weight = graph.weight(e.id);
    e.factor = &std::get<BetweenFactor>(graph.factor(e.id));
  }
  const std::vector<Eigen::Matrix3d> R = solve_rotations(graph, g, &cache_->solver, cache_->analysed);
  cache_->analysed = true;
  std::map<Key, Eigen::Matrix3d> out;
  for (std::size_t p = 0; p < g.keys.size(); ++p) out.emplace(g.keys[p], R[p]);
  return out;
}

void chordal_initialization(PoseGraph& graph) {
  if (graph.poses().size() < 2) return;
  const Indexed g = index_graph(graph);
  const std::vector<Key>& keys = g.keys;
  const std::size_t gauge = g.gauge;
  const Key gauge_key = keys[gauge];
  const std::vector<Edge>& edges = g.edges;
  const std::vector<Eigen::Matrix3d> R = solve_rotations(graph, g);

  // Translations with rotations fixed: t_err = A (t_j - t_i) - c, A = Z_R^T R_i^T, c = Z_R^T Z_t.
  const Eigen::Vector3d t_gauge = graph.pose(gauge_key).translation();
  BlockNormalEquations trans(keys.size(), gauge, 1, edges.size());
  for (const Edge& e : edges) {
    const Eigen::Matrix3d A = e.factor->measured.linear().transpose() * R[e.i].transpose();
    const Eigen::Vector3d c = e.factor->measured.linear().transpose() * e.factor->measured.translation();
    const Eigen::Matrix3d W = e.weight * e.factor->information.bottomRightCorner<3, 3>();
    const Eigen::Matrix3d H = A.transpose() * W * A;
    const Eigen::Vector3d g = A.transpose() * W * c;
    const bool gi = trans.is_gauge(e.i), gj = trans.is_gauge(e.j);
    if (!gi) {
      trans.add_block(e.i, e.i, H);
      trans.rhs(e.i) -= g;
    }
    if (!gj) {
      trans.add_block(e.j, e.j, H);
      trans.rhs(e.j) += g;
    }
    if (!gi && !gj) {
      trans.add_block(e.i, e.j, -H);
      trans.add_block(e.j, e.i, -H);
    }
    if (gi && !gj) trans.rhs(e.j) += H * t_gauge;
    if (gj && !gi) trans.rhs(e.i) += H * t_gauge;
  }
  const Eigen::MatrixXd t = trans.solve("translation");
  for (std::size_t p = 0; p < keys.size(); ++p) {
    if (trans.is_gauge(p)) continue;
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.linear() = R[p];
    X.translation() = t.middleRows(trans.row(p), 3);
    graph.set_pose(keys[p], X);
  }
}

}  // namespace colrio::backend
