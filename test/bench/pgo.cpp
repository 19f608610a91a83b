// colrio_bench pgo: batch pose-graph optimisation of a g2o file (chordal initialisation, then LM;
// a 2D file natively in 2D), optionally with random outlier loop closures resolved by the robust
// pipeline (noise calibrated on the odometry unless --uncalibrated).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <iostream>
#include <nlohmann/json.hpp>
#include <random>

#include "bench_command.hpp"
#include "colrio/backend/chordal_initialization.hpp"
#include "colrio/backend/g2o_graph.hpp"
#include "colrio/backend/gnc.hpp"
#include "colrio/backend/levenberg_marquardt.hpp"
#include "colrio/backend/planar_solver.hpp"
#include "colrio/io/g2o.hpp"

namespace {

using namespace colrio;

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

int run_pgo(int argc, char** argv) {
  CLI::App app{"Pose-graph optimisation of a g2o file: chordal initialisation + LM (Ceres)"};
  std::string path;
  int threads = 1;
  bool verbose = false;
  double outlier_fraction = 0.0;
  int inner_iterations = 10;
  std::uint64_t seed = 1;
  app.add_option("--g2o", path, "g2o file (VERTEX_SE3:QUAT/EDGE_SE3:QUAT or VERTEX_SE2/EDGE_SE2)")->required();
  app.add_option("--threads", threads, "Ceres threads")->check(CLI::Range(1, 64));
  app.add_option("--outliers", outlier_fraction,
                 "add this many random loop closures, as a fraction of the file's loop closures; solved with GNC-TLS")
      ->check(CLI::Range(0.0, 10.0));
  app.add_option("--seed", seed, "random seed for the outliers");
  app.add_option("--gnc-inner", inner_iterations, "LM iterations per GNC step")->check(CLI::Range(1, 100));
  app.add_flag("--verbose", verbose, "Ceres' full report on stderr");
  bool planar_as_3d = false;
  bool uncalibrated = false;
  app.add_flag("--uncalibrated", uncalibrated,
               "with outliers: trust the file's information as it is (no noise calibration on the odometry)");
  app.add_flag("--planar-as-3d", planar_as_3d,
               "solve a 2D graph as planar 3D poses in Ceres instead of natively in 2D (without outliers)");
  CLI11_PARSE(app, argc, argv);

  return bench::run_and_print("pgo", [&] {
    const io::G2oGraph g2o = io::read_g2o(path);
    std::vector<backend::FactorId> original;
    backend::PoseGraph graph = backend::to_pose_graph(g2o, true, &original);
    std::size_t loops = 0;
    for (const backend::FactorId id : original) loops += graph.entry(id).known_inlier ? 0 : 1;
    std::mt19937_64 rng(seed);
    const std::vector<backend::FactorId> outliers = add_random_loop_closures(
        graph, static_cast<std::size_t>(std::llround(outlier_fraction * loops)), g2o.planar, rng);
    const bool robust = !outliers.empty();
    std::cerr << "pgo: " << graph.poses().size() << " poses, " << graph.num_factors() << " edges, chi2 of the file "
              << graph.chi2() << '\n';

    // The native 2D graph, built like `graph` before the timed span (reading excluded).
    const bool native_planar = g2o.planar && !planar_as_3d && !robust;
    backend::PlanarPoseGraph planar;
    if (native_planar) planar = backend::to_planar_pose_graph(g2o);

    const std::clock_t cpu_start = std::clock();
    const auto start = std::chrono::steady_clock::now();
    // Without outliers: chordal initialisation, then LM. With outliers: robust_optimize (GNC-TLS on
    // the chordal rotation relaxation, chordal initialisation over what it kept, GNC-TLS over LM).
    backend::LevenbergMarquardtOptions options;
    options.num_threads = threads;
    options.verbose = verbose;
    int iterations = 0;
    int outer_iterations = 0;
    double noise_scale = 1.0;
    double init_s = 0.0, init_chi2 = 0.0;
    std::string message;
    if (robust) {
      backend::GncOptions gnc;
      gnc.lm = options;
      gnc.inner_iterations = inner_iterations;
      // The odometry of a g2o file is known inliers with the loop closures' noise: calibrate on it.
      gnc.calibrate_noise_scale = !uncalibrated;
      const backend::GncSummary s = backend::robust_optimize(graph, gnc);
      iterations = s.lm_iterations;
      outer_iterations = s.outer_iterations;
      noise_scale = s.noise_scale;
      message = "GNC " + std::to_string(s.outer_iterations) + " outer iterations, " +
                std::to_string(s.outliers.size()) + " rejected";
    } else if (native_planar) {
      // Natively in 2D: 3 unknowns a pose, 2D chordal initialisation, LM over Eigen's sparse Cholesky.
      backend::planar_chordal_initialization(planar);
      init_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      init_chi2 = planar.chi2();
      const backend::PlanarSolverSummary s = backend::optimize_planar(planar);
      iterations = s.iterations;
      for (const auto& [key, pose] : planar.poses) graph.set_pose(key, backend::to_isometry(pose));
      message = "planar chordal " + std::to_string(init_s) + " s (chi2 " + std::to_string(init_chi2) + "); LM chi2 " +
                std::to_string(s.final_chi2) + (s.converged ? ", converged" : ", iteration limit");
    } else {
      backend::chordal_initialization(graph);
      init_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      init_chi2 = graph.chi2();
      const backend::OptimizationSummary s = backend::optimize(graph, options);
      iterations = s.iterations;
      message = "chordal " + std::to_string(init_s) + " s (chi2 " + std::to_string(init_chi2) + "); " + s.message;
    }
    const double time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double cpu_s = double(std::clock() - cpu_start) / CLOCKS_PER_SEC;
    std::cerr << "pgo: " << message << '\n';

    nlohmann::json out;
    out["graph"] = path;
    out["poses"] = graph.poses().size();
    out["edges"] = graph.num_factors();
    out["chi2"] = graph.chi2();  // with outliers: replaced below by the chi2 over accepted factors
    out["se_sync_objective"] = backend::se_sync_objective(graph, g2o.planar);
    out["time_s"] = time_s;
    out["cpu_time_s"] = cpu_s;  // process CPU time of the same span: steadier than wall time on a shared machine
    out["iterations"] = iterations;
    out["solver"] = native_planar ? "planar LM (Eigen sparse Cholesky)" : "LM (Ceres, SuiteSparse)";
    if (!robust) {
      out["init_time_s"] = init_s;
      out["init_chi2"] = init_chi2;
    } else {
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
      out["inlier_chi2"] = graph.chi2(original);
      out["chi2"] = graph.weighted_chi2();
      out["gnc_outer_iterations"] = outer_iterations;
      out["noise_scale"] = noise_scale;
    }
    return out;
  });
}

}  // namespace

COLRIO_BENCH_COMMAND("pgo", "pose-graph optimisation of a g2o file (--g2o FILE [--outliers F --seed S])", run_pgo);
