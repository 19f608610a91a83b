// colrio_bench gicp: aligns a source scan to a target scan with our GICP and reports accuracy
// against a reference transform and timings. The target is built once (as a scan-to-map
// odometry reuses its map); each run times a "frame": preprocessing of the raw source
// (downsampling + covariances) plus the alignment, as in DESIGN.md section 8. With --kdtree it
// also compares our kd-tree with PCL's and nanoflann's on the same clouds (kdtree_compare.hpp).
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench_command.hpp"
#include "kdtree_compare.hpp"
#include "colrio/geometry/so3.hpp"
#include "colrio/io/pcd.hpp"
#include "colrio/registration/gicp.hpp"

namespace {

using namespace colrio::bench;  // Clock, ms_since, quantile, median, process_cpu_s
namespace reg = colrio::registration;



Eigen::Isometry3d read_matrix4(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open reference transform");
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i)
    if (!(in >> m(i / 4, i % 4)))
      throw std::runtime_error(path + ": expected 16 numbers (a 4x4 matrix), got " + std::to_string(i));
  if (!m.allFinite() || !m.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1)))
    throw std::runtime_error(path + ": not a rigid 4x4 transform (last row must be 0 0 0 1)");
  Eigen::Isometry3d T;
  T.matrix() = m;
  // Re-orthonormalise the printed rotation (6 significant digits).
  T.linear() = Eigen::Quaterniond(m.topLeftCorner<3, 3>()).normalized().toRotationMatrix();
  return T;
}

// The fixed start offset of --perturb: 0.5 m and 10 degrees about a tilted axis.
Eigen::Isometry3d perturbation() {
  Eigen::Isometry3d P = Eigen::Isometry3d::Identity();
  P.linear() = colrio::geometry::so3_exp(Eigen::Vector3d(0.3, -0.2, 1.0).normalized() * (10.0 * M_PI / 180.0))
                   .toRotationMatrix();
  P.translation() = Eigen::Vector3d(1.0, 1.0, 0.2).normalized() * 0.5;
  return P;
}

int run_gicp(int argc, char** argv) {
  CLI::App app{"GICP accuracy and speed on a scan pair"};
  std::string target_path, source_path, reference_path;
  reg::GicpSettings settings;
  int runs = 20;
  bool perturb = false, no_intensity = false;
  std::string kdtree;
  app.add_option("--target", target_path, "target PCD")->required();
  app.add_option("--source", source_path, "source PCD")->required();
  app.add_option("--reference", reference_path, "4x4 T_target_source text file to compare with");
  app.add_option("--threads", settings.num_threads, "threads")->check(CLI::Range(1, 64));
  app.add_option("--voxel", settings.voxel_size, "voxel size in metres")->check(CLI::PositiveNumber);
  app.add_option("--max-correspondence", settings.max_correspondence_distance, "metres")
      ->check(CLI::PositiveNumber);
  app.add_option("--intensity-weight", settings.intensity_weight,
                 "metres equivalent to the full normalised intensity range")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--covariance-neighbours", settings.covariance_neighbours, "neighbours per point covariance")
      ->check(CLI::Range(5, reg::KdTree::kMaxK));
  app.add_option("--runs", runs, "timed runs")->check(CLI::Range(1, 10000));
  app.add_flag("--perturb", perturb, "start 0.5 m and 10 deg away from the reference instead of at identity");
  app.add_flag("--no-intensity", no_intensity, "turn the intensity stage off");
  app.add_option("--kdtree", kdtree,
                 "also time kd-tree build and k-nearest queries (k 10, 20) on the downsampled clouds: ours "
                 "against PCL's KdTreeFLANN, nanoflann or both (all), --runs times")
      ->check(CLI::IsMember({"ours", "pcl", "nanoflann", "all"}));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  settings.use_intensity = !no_intensity;

  return colrio::bench::run_and_print("gicp", [&] {
    const colrio::geometry::PointCloud target_raw = colrio::io::read_pcd(target_path);
    const colrio::geometry::PointCloud source_raw = colrio::io::read_pcd(source_path);
    const bool have_reference = !reference_path.empty();
    const Eigen::Isometry3d reference =
        have_reference ? read_matrix4(reference_path) : Eigen::Isometry3d::Identity();
    // Like the upstream test, start from identity (the pair is 0.5 m and 0.6 deg apart), or
    // from 0.5 m and 10 deg away from the reference with --perturb.
    const Eigen::Isometry3d initial = perturb ? reference * perturbation() : Eigen::Isometry3d::Identity();

    reg::Gicp gicp(settings);
    reg::KdTreeTarget target;
    const auto t_target = Clock::now();
    gicp.build_target(target_raw, target);
    const double target_ms = ms_since(t_target);

    reg::GicpCloud source;
    reg::GicpResult result;
    std::vector<double> total_ms, align_ms, preprocess_ms, total_cpu_ms;
    for (int r = 0; r < runs; ++r) {
      const double cpu0 = 1e3 * process_cpu_s();
      const auto t0 = Clock::now();
      gicp.preprocess(source_raw, source);
      const auto t1 = Clock::now();
      result = gicp.align(target, source, initial);
      preprocess_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
      align_ms.push_back(ms_since(t1));
      total_ms.push_back(ms_since(t0));
      total_cpu_ms.push_back(1e3 * process_cpu_s() - cpu0);
    }

    nlohmann::json out;
    const Eigen::Isometry3d error = reference.inverse() * result.pose;
    if (have_reference) {
      out["translation_error_m"] = error.translation().norm();
      out["rotation_error_deg"] = colrio::geometry::so3_log(Eigen::Matrix3d(error.linear())).norm() * 180.0 / M_PI;
    }
    out["align_ms_median"] = median(align_ms);
    out["total_ms_median"] = median(total_ms);
    out["preprocess_ms_median"] = median(preprocess_ms);
    out["total_cpu_ms_median"] = median(total_cpu_ms);
    out["target_build_ms"] = target_ms;
    out["iterations"] = result.iterations;
    out["inliers"] = result.num_inliers;
    out["inlier_ratio"] = result.inlier_ratio;
    out["fitness"] = result.fitness;
    out["converged"] = result.converged;
    out["accepted"] = result.accepted;
    if (!result.accepted) out["failure"] = result.failure;
    out["source_points"] = source.size();
    out["target_points"] = target.cloud().size();
    out["threads"] = settings.num_threads;
    out["voxel_m"] = settings.voxel_size;
    out["intensity"] = settings.use_intensity && source.has_intensity() && target.cloud().has_intensity();
    out["perturbed"] = perturb;
    out["runs"] = runs;
    Eigen::Matrix4d pose = result.pose.matrix();
    out["pose"] = std::vector<double>(pose.data(), pose.data() + 16);  // column-major
    if (!kdtree.empty()) {
      // Source points where the alignment left them: the correspondence search's queries.
      std::vector<Eigen::Vector3f> moved;
      for (const Eigen::Vector3f& p : source.points) moved.push_back((result.pose.cast<float>() * p).eval());
      out["kdtree"] = compare_kdtrees(target.cloud().points, moved, kdtree_selection(kdtree), runs);
    }
    return out;
  });
}

}  // namespace

COLRIO_BENCH_COMMAND("gicp", "GICP on a scan pair: error vs a reference, align/total ms medians", run_gicp);
