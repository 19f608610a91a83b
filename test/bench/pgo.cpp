// colrio_bench pgo: pose-graph optimisation of a g2o file.
//   batch:       chordal initialisation, then LM (a 2D file natively in 2D, planar/);
//   --outliers:  random outlier loop closures added, resolved by the server's robust whole-graph
//                solve (chordal initialisation as the initial estimate, then IncrementalSolver::solve_all);
//   --incremental: the graph fed pose by pose through the server's IncrementalSolver::update.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>

#include "bench_command.hpp"
#include "pgo.hpp"
#include "colrio/backend/chordal_initialization.hpp"
#include "colrio/backend/g2o_graph.hpp"
#include "colrio/backend/gnc.hpp"
#include "colrio/backend/incremental_solver.hpp"
#include "colrio/backend/levenberg_marquardt.hpp"
#include "colrio/io/g2o.hpp"
#include "planar/planar_solver.hpp"
#include "rotation_prefilter/rotation_prefilter.hpp"

namespace colrio::bench {
namespace {

// The reader's repairs and derivations, on stderr (the first few: a file can repair every edge).
void print_warnings(const std::vector<std::string>& warnings) {
  const std::size_t shown = std::min<std::size_t>(warnings.size(), 10);
  for (std::size_t i = 0; i < shown; ++i) std::cerr << "pgo: warning: " << warnings[i] << '\n';
  if (warnings.size() > shown) std::cerr << "pgo: ... and " << warnings.size() - shown << " more warnings\n";
}

// Adds `count` random loop closures: random distinct non-consecutive poses, a uniformly random
// rotation (yaw only for planar graphs), a translation uniform within the extent of the initial
// positions, and the information of a randomly chosen real loop closure (identity if none).
std::vector<backend::FactorId> add_random_loop_closures(backend::PoseGraph& graph, std::size_t count, bool planar,
                                                        std::mt19937_64& rng) {
  std::vector<backend::Key> keys;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (const auto& [key, pose] : graph.poses()) {
    keys.push_back(key);
    lo = lo.cwiseMin(pose.translation());
    hi = hi.cwiseMax(pose.translation());
  }
  std::vector<backend::Matrix6d> loop_information;
  for (const auto& [id, entry] : graph.factors())
    if (const auto* b = std::get_if<backend::BetweenFactor>(&entry.factor))
      if (!backend::is_odometry(*b)) loop_information.push_back(b->information);
  if (loop_information.empty()) loop_information.push_back(backend::Matrix6d::Identity());

  std::uniform_int_distribution<std::size_t> pick(0, keys.size() - 1);
  std::uniform_int_distribution<std::size_t> pick_info(0, loop_information.size() - 1);
  std::uniform_real_distribution<double> unit(-0.5, 0.5);
  std::normal_distribution<double> normal;
  const Eigen::Vector3d extent = hi - lo;
  std::vector<backend::FactorId> ids;
  while (ids.size() < count && keys.size() > 2) {
    backend::BetweenFactor f;
    f.from = keys[pick(rng)];
    f.to = keys[pick(rng)];
    if (f.from == f.to || backend::is_odometry(f)) continue;
    Eigen::Quaterniond q;
    if (planar) {
      q = Eigen::AngleAxisd(M_PI * 2.0 * unit(rng), Eigen::Vector3d::UnitZ());
    } else {
      q = Eigen::Quaterniond(normal(rng), normal(rng), normal(rng), normal(rng)).normalized();
    }
    Eigen::Vector3d t(extent.x() * unit(rng), extent.y() * unit(rng), planar ? 0.0 : extent.z() * unit(rng));
    f.measured = geometry::make_pose(q, t);
    f.information = loop_information[pick_info(rng)];
    ids.push_back(graph.add(f));
  }
  return ids;
}

}  // namespace

BenchGraph make_bench_graph(const io::G2oGraph& g2o, const PgoArgs& args) {
  BenchGraph b;
  b.graph = backend::to_pose_graph(g2o, true, &b.original);
  for (const backend::FactorId id : b.original) b.loops += b.graph.entry(id).known_inlier ? 0 : 1;
  std::mt19937_64 rng(args.seed);
  b.outliers = add_random_loop_closures(b.graph, static_cast<std::size_t>(std::llround(args.outlier_fraction * b.loops)),
                                        g2o.planar, rng);
  std::cerr << "pgo: " << b.graph.poses().size() << " poses, " << b.graph.num_factors() << " edges, chi2 of the file "
            << b.graph.chi2() << '\n';
  return b;
}

void report_outliers(const backend::PoseGraph& graph, const std::vector<backend::FactorId>& original,
                     const std::vector<backend::FactorId>& outliers, std::size_t loops, nlohmann::json& out) {
  std::size_t true_accepted = 0, false_accepted = 0;
  for (const backend::FactorId id : original)
    if (!graph.entry(id).known_inlier && graph.weight(id) > 0.5) ++true_accepted;
  for (const backend::FactorId id : outliers)
    if (graph.weight(id) > 0.5) ++false_accepted;
  const std::size_t accepted = true_accepted + false_accepted;
  out["outliers_added"] = outliers.size();
  out["loop_closures"] = loops;
  out["accepted"] = accepted;
  out["precision"] = accepted ? double(true_accepted) / accepted : 1.0;
  out["recall"] = loops ? double(true_accepted) / loops : 1.0;
  out["inlier_chi2"] = graph.chi2(original);  // over the file's edges: the batch optimum's chi2
  out["chi2"] = graph.weighted_chi2();        // over the factors kept
}

namespace {

// What a batch solve did, for the JSON.
struct BatchResult {
  int iterations = 0;
  double init_s = 0.0, init_chi2 = 0.0;
  std::string solver, message;
  nlohmann::json robust;  ///< GNC's figures (with outliers)
};

// With outliers: the server's robust whole-graph solve, from chordal initialisation over every
// factor (the initial estimate; IncrementalSolver::solve_all's GNC-TLS then starts from the
// least-squares solution over all of them, warm started at weight 1). --rotation-prefilter weights
// the loop closures by GNC on the rotations first (bench-only, test/bench/rotation_prefilter), for
// comparison.
BatchResult solve_robust(backend::PoseGraph& graph, const PgoArgs& args, const backend::LevenbergMarquardtOptions& lm,
                         bench::Clock::time_point start) {
  BatchResult r;
  if (args.rotation_prefilter) r.robust["noise_scale"] = bench::rotation_prefilter(graph).noise_scale;
  backend::chordal_initialization(graph);  // over the factors weighted above zero
  r.init_s = std::chrono::duration<double>(bench::Clock::now() - start).count();
  r.init_chi2 = graph.weighted_chi2();
  backend::IncrementalSolverOptions options;  // the server's defaults; threads, verbosity, --coarse-stride only
  options.gnc.lm.num_threads = lm.num_threads;
  options.gnc.lm.verbose = lm.verbose;
  options.coarse_stride = args.coarse_stride;
  const backend::GncSummary s = backend::IncrementalSolver(options).solve_all(graph);
  r.solver = std::string(args.rotation_prefilter ? "rotation_prefilter + " : "") +
             "chordal initialisation, then IncrementalSolver::solve_all (GNC-TLS over LM; Ceres)";
  r.iterations = s.lm_iterations;
  r.robust["gnc_outer_iterations"] = s.outer_iterations;
  r.robust["tls_rounds"] = s.tls_rounds;
  r.message = "GNC " + std::to_string(s.outer_iterations) + " outer iterations, " + std::to_string(s.outliers.size()) +
              " rejected";
  return r;
}

BatchResult solve_least_squares(backend::PoseGraph& graph, const io::G2oGraph& g2o, bool native_planar,
                                const backend::LevenbergMarquardtOptions& lm, bench::Clock::time_point start) {
  BatchResult r;
  if (native_planar) {
    // Natively in 2D: 3 unknowns a pose, 2D chordal initialisation, LM over Eigen's sparse Cholesky.
    bench::PlanarPoseGraph planar = bench::to_planar_pose_graph(g2o);
    start = bench::Clock::now();  // the conversion is not part of the solve
    bench::planar_chordal_initialization(planar);
    r.init_s = std::chrono::duration<double>(bench::Clock::now() - start).count();
    r.init_chi2 = planar.chi2();
    const bench::PlanarSolverSummary s = bench::optimize_planar(planar);
    r.iterations = s.iterations;
    for (const auto& [key, pose] : planar.poses) graph.set_pose(key, bench::to_isometry(pose));
    r.solver = "planar LM (Eigen sparse Cholesky)";
    r.message = "LM chi2 " + std::to_string(s.final_chi2) + (s.converged ? ", converged" : ", iteration limit");
  } else {
    backend::chordal_initialization(graph);
    r.init_s = std::chrono::duration<double>(bench::Clock::now() - start).count();
    r.init_chi2 = graph.chi2();
    const backend::OptimizationSummary s = backend::optimize(graph, lm);
    r.iterations = s.iterations;
    r.solver = "LM (Ceres, SuiteSparse)";
    r.message = s.message;
  }
  return r;
}

nlohmann::json run_batch(const io::G2oGraph& g2o, const PgoArgs& args) {
  BenchGraph b = make_bench_graph(g2o, args);
  const bool robust = !b.outliers.empty();
  const bool native_planar = g2o.planar && !args.planar_as_3d && !robust;
  backend::LevenbergMarquardtOptions lm;
  lm.num_threads = args.threads;
  lm.verbose = args.verbose;

  const double cpu_start = bench::process_cpu_s();
  const auto start = bench::Clock::now();
  const BatchResult r = robust ? solve_robust(b.graph, args, lm, start)
                               : solve_least_squares(b.graph, g2o, native_planar, lm, start);
  const double time_s = std::chrono::duration<double>(bench::Clock::now() - start).count();
  const double cpu_s = bench::process_cpu_s() - cpu_start;
  std::cerr << "pgo: " << (r.init_s > 0.0 ? "chordal " + std::to_string(r.init_s) + " s (chi2 " +
                                                std::to_string(r.init_chi2) + "); "
                                          : std::string())
            << r.message << '\n';

  nlohmann::json out;
  out["poses"] = b.graph.poses().size();
  out["edges"] = b.graph.num_factors();
  out["chi2"] = b.graph.chi2();  // with outliers: replaced by the chi2 over accepted factors
  out["se_sync_objective"] = backend::se_sync_objective(b.graph, g2o.planar);
  out["time_s"] = time_s;
  out["cpu_time_s"] = cpu_s;  // process CPU time of the same span: steadier than wall time on a shared machine
  out["iterations"] = r.iterations;
  out["solver"] = r.solver;
  out["init_time_s"] = r.init_s;
  out["init_chi2"] = r.init_chi2;
  if (robust) {
    report_outliers(b.graph, b.original, b.outliers, b.loops, out);
    out.update(r.robust);
  }
  return out;
}

int run_pgo(int argc, char** argv) {
  CLI::App app{"Pose-graph optimisation of a g2o file: chordal initialisation + LM (Ceres), robust with outliers, "
               "or fed pose by pose to the server's incremental solver"};
  PgoArgs args;
  app.add_option("--g2o", args.path, "g2o file (VERTEX_SE3:QUAT/EDGE_SE3:QUAT or VERTEX_SE2/EDGE_SE2; edge-only files too)")
      ->required();
  app.add_option("--threads", args.threads, "Ceres threads")->check(CLI::Range(1, 64));
  app.add_option("--outliers", args.outlier_fraction,
                 "add this many random loop closures, as a fraction of the file's loop closures, solved as the server "
                 "does: chordal initialisation (initial estimate), then IncrementalSolver::solve_all (GNC-TLS)")
      ->check(CLI::Range(0.0, 10.0));
  app.add_option("--seed", args.seed, "random seed for the outliers");
  app.add_flag("--verbose", args.verbose, "Ceres' full report on stderr");
  app.add_flag("--rotation-prefilter", args.rotation_prefilter,
               "with outliers: the initial estimate step first weights the loop closures by GNC-TLS on the chordal "
               "rotation relaxation (bench-only, not run by the server; noise calibrated on the odometry), "
               "then chordal initialisation over those kept; solve_all starts from these weights");
  app.add_option("--coarse-stride", args.coarse_stride,
                 "IncrementalSolverOptions::coarse_stride for solve_all (1: GNC on the whole graph, not its coarsened copy)")
      ->check(CLI::Range(1, 1000));
  app.add_flag("--planar-as-3d", args.planar_as_3d,
               "solve a 2D graph as planar 3D poses in Ceres instead of natively in 2D (without outliers)");
  app.add_flag("--strict", args.strict,
               "refuse information matrices that are not positive definite instead of repairing them");
  app.add_flag("--incremental", args.incremental,
               "feed the graph pose by pose (id order) to IncrementalSolver::update: each pose at the previous one "
               "composed with its odometry edge, the odometry as known inliers, and EVERY loop edge of the file to an "
               "earlier pose as a graduated factor to be checked (as the server adds inter-robot loops); then one "
               "solve_all. 2D files run as planar 3D");
  CLI11_PARSE(app, argc, argv);

  return bench::run_and_print("pgo", [&] {
    io::G2oReadOptions read_options;
    read_options.strict = args.strict;
    const io::G2oGraph g2o = io::read_g2o(args.path, read_options);
    print_warnings(g2o.warnings);
    nlohmann::json out = args.incremental ? run_incremental(g2o, args) : run_batch(g2o, args);
    out["graph"] = args.path;
    out["vertices_derived"] = g2o.vertices_derived;
    out["reader_warnings"] = g2o.warnings.size();
    return out;
  });
}

}  // namespace
}  // namespace colrio::bench

COLRIO_BENCH_COMMAND("pgo",
                     "pose-graph optimisation of a g2o file (--g2o FILE [--outliers F --seed S] [--incremental])",
                     colrio::bench::run_pgo);
