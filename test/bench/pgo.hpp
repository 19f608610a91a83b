#pragma once
// colrio_bench pgo's pieces shared by its batch (pgo.cpp) and incremental (pgo_incremental.cpp) runs.
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "colrio/backend/pose_graph.hpp"
#include "colrio/io/g2o.hpp"

namespace colrio::bench {

struct PgoArgs {
  std::string path;
  int threads = 1;
  bool verbose = false;
  double outlier_fraction = 0.0;
  std::uint64_t seed = 1;
  bool planar_as_3d = false;
  bool strict = false;
  bool incremental = false;
  bool rotation_prefilter = false;
  int coarse_stride = 20;  ///< IncrementalSolverOptions::coarse_stride (the server's default)
};

// The file's graph with its odometry as known inliers and the requested random outliers added.
struct BenchGraph {
  backend::PoseGraph graph;
  std::vector<backend::FactorId> original;  ///< the file's edges, in file order
  std::vector<backend::FactorId> outliers;  ///< the random loop closures added
  std::size_t loops = 0;                    ///< the file's edges that are not odometry
};

/// The file's graph (odometry = edges between consecutive ids, known inliers) with
/// round(outlier_fraction x loops) random loop closures added (seeded).
BenchGraph make_bench_graph(const io::G2oGraph& g2o, const PgoArgs& args);

/// Precision and recall of the loop closures `graph` kept (weight > 0.5) among the file's edges
/// `original` and the added `outliers` (ids in `graph`), "inlier_chi2" over `original` (the batch
/// optimum's chi2) and "chi2" over the factors kept.
void report_outliers(const backend::PoseGraph& graph, const std::vector<backend::FactorId>& original,
                     const std::vector<backend::FactorId>& outliers, std::size_t loops, nlohmann::json& out);

/// --incremental (pgo_incremental.cpp).
nlohmann::json run_incremental(const io::G2oGraph& g2o, const PgoArgs& args);

}  // namespace colrio::bench
