#include "colrio/backend/pcm.hpp"

#include <algorithm>
#include <array>
#include <map>
#include <numeric>
#include <stdexcept>
#include <string>
#include <unordered_map>

#include <Eigen/Cholesky>

#include "colrio/backend/chi_square.hpp"

namespace colrio::backend {
namespace {

// Adjoint of T for (rotation, translation) tangents: Exp(Ad_T x) T = T Exp(x).
Matrix6d adjoint(const Eigen::Isometry3d& T) {
  Matrix6d A = Matrix6d::Zero();
  const Eigen::Matrix3d R = T.linear();
  A.topLeftCorner<3, 3>() = R;
  A.bottomRightCorner<3, 3>() = R;
  A.bottomLeftCorner<3, 3>() = geometry::hat(T.translation()) * R;
  return A;
}

// Fixed-size bitset rows for clique search.
class BitMatrix {
 public:
  explicit BitMatrix(std::size_t n) : n_(n), words_((n + 63) / 64), bits_(n * words_, 0) {}
  void set(std::size_t i, std::size_t j) { bits_[i * words_ + j / 64] |= std::uint64_t{1} << (j % 64); }
  bool test(std::size_t i, std::size_t j) const { return (bits_[i * words_ + j / 64] >> (j % 64)) & 1U; }

 private:
  std::size_t n_, words_;
  std::vector<std::uint64_t> bits_;
};

class ExactClique {
 public:
  ExactClique(const BitMatrix& adj, std::size_t n) : adj_(adj), n_(n) {}
  std::vector<std::size_t> run() {
    std::vector<std::size_t> all(n_);
    std::iota(all.begin(), all.end(), 0);
    std::vector<std::size_t> current;
    expand(current, all);
    return best_;
  }

 private:
  // Greedy colouring: vertices of one colour are pairwise non-adjacent, so a clique takes at most
  // one vertex per colour, and the colour count bounds what a branch can still add.
  void colour(const std::vector<std::size_t>& p, std::vector<std::size_t>& order, std::vector<int>& bound) const {
    std::vector<std::vector<std::size_t>> classes;
    for (const std::size_t v : p) {
      std::size_t c = 0;
      for (; c < classes.size(); ++c) {
        bool conflict = false;
        for (const std::size_t u : classes[c]) conflict = conflict || adj_.test(u, v);
        if (!conflict) break;
      }
      if (c == classes.size()) classes.emplace_back();
      classes[c].push_back(v);
    }
    order.clear();
    bound.clear();
    for (std::size_t c = 0; c < classes.size(); ++c)
      for (const std::size_t v : classes[c]) {
        order.push_back(v);
        bound.push_back(static_cast<int>(c) + 1);
      }
  }
  void expand(std::vector<std::size_t>& current, std::vector<std::size_t> p) {
    std::vector<std::size_t> order;
    std::vector<int> bound;
    colour(p, order, bound);
    for (std::size_t i = order.size(); i-- > 0;) {
      if (current.size() + bound[i] <= best_.size()) return;
      const std::size_t v = order[i];
      current.push_back(v);
      std::vector<std::size_t> next;
      for (std::size_t k = 0; k < i; ++k)
        if (adj_.test(v, order[k])) next.push_back(order[k]);
      if (next.empty()) {
        if (current.size() > best_.size()) best_ = current;
      } else {
        expand(current, next);
      }
      current.pop_back();
    }
  }
  const BitMatrix& adj_;
  std::size_t n_;
  std::vector<std::size_t> best_;
};

// Odometry-composed poses P along a chain and running sums C of the world-frame odometry
// covariance: C[x] sums the links before chain position x.
struct OdometryChain {
  std::unordered_map<Key, std::size_t> position;
  std::vector<Eigen::Isometry3d> P;
  std::vector<Matrix6d> C;
  Matrix6d path(std::size_t x, std::size_t y) const { return x < y ? C[y] - C[x] : C[x] - C[y]; }
};

OdometryChain compose_chain(const PoseGraph& graph, const std::vector<Key>& chain) {
  std::map<std::pair<Key, Key>, const BetweenFactor*> links;
  for (const auto& [id, entry] : graph.factors())
    if (const auto* b = std::get_if<BetweenFactor>(&entry.factor)) links.emplace(std::make_pair(b->from, b->to), b);
  OdometryChain out;
  out.P.assign(chain.size(), Eigen::Isometry3d::Identity());
  out.C.assign(chain.size(), Matrix6d::Zero());
  for (std::size_t k = 0; k < chain.size(); ++k) {
    out.position.emplace(chain[k], k);
    if (k == 0) continue;
    Eigen::Isometry3d O;
    Matrix6d Sigma;
    if (const auto it = links.find({chain[k - 1], chain[k]}); it != links.end()) {
      O = it->second->measured;
      Sigma = it->second->information.inverse();
    } else if (const auto back = links.find({chain[k], chain[k - 1]}); back != links.end()) {
      O = back->second->measured.inverse();
      const Matrix6d A = adjoint(back->second->measured);  // tangent of Z^-1 is -Ad_Z times Z's
      Sigma = A * back->second->information.inverse() * A.transpose();
    } else {
      throw std::invalid_argument("no odometry factor between keys " + std::to_string(chain[k - 1]) + " and " +
                                  std::to_string(chain[k]));
    }
    out.P[k] = out.P[k - 1] * O;
    const Matrix6d A = adjoint(out.P[k]);
    out.C[k] = out.C[k - 1] + A * Sigma * A.transpose();
  }
  return out;
}

// A loop closure seen from the chain: W = P_a Z P_b^-1 (identity if consistent with odometry).
struct ChainLoop {
  std::size_t a, b;  // chain positions
  Eigen::Isometry3d W, W_inv;
  Matrix6d Ad_W;
  Matrix6d S;  // world-frame covariance of Z (left perturbation of P_a Z)
};

ChainLoop chain_loop(const PoseGraph& graph, const OdometryChain& odo, FactorId id) {
  const auto* f = std::get_if<BetweenFactor>(&graph.factor(id));
  if (!f) throw std::invalid_argument("loop candidate " + std::to_string(id) + " is not a between factor");
  const auto a = odo.position.find(f->from), b = odo.position.find(f->to);
  if (a == odo.position.end() || b == odo.position.end())
    throw std::invalid_argument("loop candidate " + std::to_string(id) + " leaves the chain");
  const Eigen::Isometry3d PaZ = odo.P[a->second] * f->measured;
  const Eigen::Isometry3d W = PaZ * odo.P[b->second].inverse();
  const Matrix6d A = adjoint(PaZ);
  return {a->second, b->second, W, W.inverse(), adjoint(W), A * f->information.inverse() * A.transpose()};
}

// e' S^-1 e < gate, rejecting early on the rotation block (a lower bound of the full distance).
bool within_gate(const Eigen::Isometry3d& E, const Matrix6d& S, double gate) {
  const Eigen::Vector3d e_rot = geometry::so3_log(Eigen::Matrix3d(E.linear()));
  const Eigen::Matrix3d S_rot = S.topLeftCorner<3, 3>();
  const Eigen::LLT<Eigen::Matrix3d> llt_rot(S_rot);
  if (llt_rot.info() == Eigen::Success && e_rot.dot(llt_rot.solve(e_rot)) >= gate) return false;
  const geometry::Vector6d e = geometry::se3_log(E);
  const Eigen::LLT<Matrix6d> llt(S);
  return llt.info() == Eigen::Success && e.dot(llt.solve(e)) < gate;
}

}  // namespace

std::vector<FactorId> odometry_consistent(const PoseGraph& graph, const std::vector<Key>& chain,
                                          const std::vector<FactorId>& candidates, double probability) {
  const OdometryChain odo = compose_chain(graph, chain);
  const double gate = chi_square_quantile(probability, 6);
  std::vector<FactorId> out;
  for (const FactorId id : candidates) {
    const ChainLoop l = chain_loop(graph, odo, id);
    // W = Exp(d_a + (Z noise) - Ad_W d_b) W. Links between the ends enter with -Ad_W (a < b) or I
    // (b < a); links before both only conjugate W, which leaves the distance unchanged.
    const std::size_t lo = std::min(l.a, l.b), hi = std::max(l.a, l.b);
    const Matrix6d M = l.a < l.b ? Matrix6d(-l.Ad_W) : Matrix6d(Matrix6d::Identity());
    Matrix6d S = l.S;
    S.noalias() += M * (odo.C[hi] - odo.C[lo]) * M.transpose();
    if (within_gate(l.W, S, gate)) out.push_back(id);
  }
  return out;
}


std::vector<std::size_t> maximum_clique(const std::vector<std::vector<std::size_t>>& adjacency, bool exact,
                                        int greedy_starts) {
  const std::size_t n = adjacency.size();
  if (n == 0) return {};
  BitMatrix adj(n);
  for (std::size_t i = 0; i < n; ++i)
    for (const std::size_t j : adjacency[i]) {
      if (j >= n) throw std::invalid_argument("maximum_clique: neighbour index out of range");
      if (i != j) {
        adj.set(i, j);
        adj.set(j, i);
      }
    }
  std::vector<std::size_t> best;
  if (exact) {
    best = ExactClique(adj, n).run();
  } else {
    std::vector<std::size_t> degree(n, 0);
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = 0; j < n; ++j) degree[i] += (i != j && adj.test(i, j)) ? 1 : 0;
    std::vector<std::size_t> by_degree(n);
    std::iota(by_degree.begin(), by_degree.end(), 0);
    std::stable_sort(by_degree.begin(), by_degree.end(), [&](std::size_t a, std::size_t b) { return degree[a] > degree[b]; });
    const std::size_t starts = std::min<std::size_t>(n, static_cast<std::size_t>(std::max(1, greedy_starts)));
    for (std::size_t s = 0; s < starts; ++s) {
      // Grow from one start, adding the highest-degree vertex adjacent to the whole clique so far.
      std::vector<std::size_t> clique{by_degree[s]};
      for (const std::size_t v : by_degree) {
        if (v == by_degree[s]) continue;
        bool all = true;
        for (const std::size_t u : clique)
          if (!adj.test(u, v)) {
            all = false;
            break;
          }
        if (all) clique.push_back(v);
      }
      if (clique.size() > best.size()) best = std::move(clique);
    }
  }
  std::sort(best.begin(), best.end());
  return best;
}

std::vector<FactorId> pcm_consistent_set(const PoseGraph& graph, const std::vector<Key>& chain,
                                         const std::vector<FactorId>& candidates, const PcmOptions& options) {
  if (candidates.empty()) return {};
  const OdometryChain odo = compose_chain(graph, chain);
  std::vector<ChainLoop> loops;
  for (const FactorId id : candidates) loops.push_back(chain_loop(graph, odo, id));

  // For loops k = (a, b), l = (c, d), to first order with W_k W_l^-1 near identity:
  //   log(W_k W_l^-1) = (d_a - d_c) + Ad_Wk (d_d - d_b) + (Z_k noise) - (Z_l noise),
  // where d_x = sum of the world-frame odometry noises of the links before x. Per link the
  // coefficient is alpha I + beta Ad_Wk, constant between consecutive sorted ends, so the path part
  // of the covariance is a few running-sum differences.
  const double gate = chi_square_quantile(options.probability, 6);
  const std::vector<Matrix6d>& C = odo.C;
  auto consistent = [&](const ChainLoop& lk, const ChainLoop& ll) {
    struct End {
      std::size_t at;
      int alpha, beta;
    };
    std::array<End, 4> ends{{{lk.a, 1, 0}, {ll.a, -1, 0}, {ll.b, 0, 1}, {lk.b, 0, -1}}};
    std::sort(ends.begin(), ends.end(), [](const End& x, const End& y) { return x.at < y.at; });
    // A link k lies before end x when k < x: links in [ends[i].at, ends[i+1].at) lie before ends i+1..3.
    Matrix6d S = lk.S + ll.S;
    int alpha = 0, beta = 0;
    for (int i = 3; i >= 1; --i) {
      alpha += ends[i].alpha;
      beta += ends[i].beta;
      if (ends[i].at == ends[i - 1].at || (alpha == 0 && beta == 0)) continue;
      const Matrix6d U = C[ends[i].at] - C[ends[i - 1].at];
      const Matrix6d M = alpha * Matrix6d::Identity() + beta * lk.Ad_W;
      S.noalias() += M * U * M.transpose();
    }
    return within_gate(lk.W * ll.W_inv, S, gate);
  };
  std::vector<std::vector<std::size_t>> adjacency(loops.size());
  for (std::size_t k = 0; k < loops.size(); ++k) {
    for (std::size_t l = k + 1; l < loops.size(); ++l) {
      if (consistent(loops[k], loops[l])) {
        adjacency[k].push_back(l);
        adjacency[l].push_back(k);
      }
    }
  }
  const std::vector<std::size_t> clique =
      maximum_clique(adjacency, loops.size() <= options.exact_max_size, options.greedy_starts);
  std::vector<FactorId> out;
  for (const std::size_t i : clique) out.push_back(candidates[i]);
  return out;
}

}  // namespace colrio::backend
