// colrio_bench graph-check: a mission's final pose graph held against ground truth. For each class
// of factor (odometry, intra-robot loop, inter-robot loop, UWB range) it asks whether the stated
// information matches the error the measurement really has (normalised error at the true poses:
// 1 when consistent, above 1 when the factor is overconfident) and counts false loops (far from
// the true relative pose); it re-solves the graph with the classes re-weighted, so that a back-end
// that degrades its odometry can be diagnosed from one recorded run instead of by re-running
// missions. Only factors of positive weight are in the file: GNC's outliers are not checked.
//
// Input: the server's output directory (graph.g2o, keyframes.csv, ranges.csv) and the dataset's
// ground_truth directory (robot_N.tum).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <stdexcept>

#include "bench_command.hpp"
#include "colrio/backend/levenberg_marquardt.hpp"
#include "colrio/backend/pose_graph.hpp"
#include "colrio/backend/range_alignment.hpp"
#include "colrio/backend/swarm_mapper.hpp"
#include "colrio/backend/variance_components.hpp"
#include "colrio/eval/alignment.hpp"
#include "colrio/geometry/so3.hpp"
#include "colrio/io/g2o.hpp"
#include "colrio/io/trajectory.hpp"

namespace {

using namespace colrio;
using backend::Key;

struct KeyframeRef {
  std::uint16_t robot = 0;
  double stamp = 0.0;
};

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  for (std::string field; std::getline(ss, field, ',');) out.push_back(field);
  return out;
}

// Trajectory ids are handed out in the order robots' first keyframes reach the mapper, which is
// the order of keyframes.csv; the key packs trajectory << 32 | index.
std::map<Key, KeyframeRef> read_keyframes(const std::string& path, std::map<std::uint16_t, std::size_t>& trajectory_of) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read '" + path + "'");
  std::string line;
  std::getline(in, line);
  std::map<std::pair<std::uint16_t, std::uint64_t>, std::size_t> ids;
  std::map<Key, KeyframeRef> out;
  for (std::size_t n = 2; std::getline(in, line); ++n) {
    const auto f = split_csv(line);
    if (f.size() < 4) throw std::runtime_error(path + ":" + std::to_string(n) + ": fewer than 4 fields");
    const auto robot = static_cast<std::uint16_t>(std::stoul(f[0]));
    const auto session = std::stoull(f[1]);
    const auto it = ids.emplace(std::make_pair(robot, session), ids.size()).first;
    if (trajectory_of.count(robot) && trajectory_of[robot] != it->second)
      throw std::runtime_error(path + ": robot " + f[0] + " has several sessions; graph-check takes one per robot");
    trajectory_of[robot] = it->second;
    out[(static_cast<Key>(it->second) << 32) | std::stoul(f[2])] = {robot, std::stod(f[3])};
  }
  return out;
}

// Truth at `stamp`, interpolated between the bracketing samples.
Eigen::Isometry3d truth_at(const backend::StampedTrajectory& gt, double stamp) {
  const auto T = backend::interpolate_pose(gt, stamp);
  if (!T) throw std::runtime_error("no ground truth around t = " + std::to_string(stamp));
  return *T;
}

// Joint ATE: one SE(3) alignment of every keyframe estimate onto truth.
double joint_ate(const backend::PoseGraph& graph, const std::map<Key, Eigen::Isometry3d>& truth) {
  Eigen::Matrix3Xd est(3, truth.size()), gt(3, truth.size());
  std::size_t i = 0;
  for (const auto& [key, T] : truth) {
    est.col(i) = graph.pose(key).translation();
    gt.col(i++) = T.translation();
  }
  const eval::Similarity3 S = eval::umeyama(est, gt, false);
  double sse = 0.0;
  for (std::size_t c = 0; c < i; ++c)
    sse += (S.rotation * est.col(static_cast<Eigen::Index>(c)) + S.translation - gt.col(static_cast<Eigen::Index>(c)))
               .squaredNorm();
  return std::sqrt(sse / static_cast<double>(i));
}

// Each trajectory aligned to its own truth: its shape, whatever frame it is in.
nlohmann::json ate_by_trajectory(const backend::PoseGraph& graph, const std::map<Key, Eigen::Isometry3d>& truth,
                                 const std::map<std::uint32_t, std::uint16_t>& robot_of) {
  std::map<std::uint32_t, std::map<Key, Eigen::Isometry3d>> split;
  for (const auto& [key, T] : truth) split[static_cast<std::uint32_t>(key >> 32)].emplace(key, T);
  nlohmann::json out;
  for (const auto& [trajectory, poses] : split) out[std::to_string(robot_of.at(trajectory))] = joint_ate(graph, poses);
  return out;
}

// A loop this far from the true relative pose joins the wrong places: a false loop.
constexpr double kFalseLoopMetres = 0.5, kFalseLoopDegrees = 5.0;

struct ClassStats {
  std::vector<double> nees, translation_error, rotation_error_deg, stated_sigma_m;
  std::size_t false_loops = 0;
  nlohmann::json json() const {
    double mean = 0.0;
    for (const double v : nees) mean += v;
    return {{"count", nees.size()},
            {"nees_per_dof_mean", nees.empty() ? 0.0 : mean / static_cast<double>(nees.size())},
            {"nees_per_dof_median", bench::median(nees)},
            {"translation_error_m_median", bench::median(translation_error)},
            {"translation_error_m_p90", bench::quantile(translation_error, 0.9)},
            {"rotation_error_deg_median", bench::median(rotation_error_deg)},
            {"stated_sigma_m_median", bench::median(stated_sigma_m)},
            {"false", false_loops}};
  }
};

int run_graph_check(int argc, char** argv) {
  CLI::App app{"A mission's final pose graph against ground truth: factor consistency and re-weighted solves"};
  std::string server, gt_dir;
  double loop_scale = 1.0, odometry_scale = 1.0, range_scale = 1.0;
  bool no_ranges = false, no_inter = false;
  int vce_rounds = 0;
  std::vector<std::string> vce_classes{"odometry", "loops"};  // the server's (SwarmMapperConfig::calibrate_noise)
  double bias_sigma = backend::SwarmMapperConfig{}.range_bias_sigma;
  app.add_option("--server", server, "central_server output directory (graph.g2o, keyframes.csv, ranges.csv)")
      ->required();
  app.add_option("--gt", gt_dir, "ground-truth directory with robot_N.tum")->required();
  app.add_option("--loop-scale", loop_scale, "multiply every loop closure's information by this in the re-solve")
      ->check(CLI::PositiveNumber);
  app.add_option("--odometry-scale", odometry_scale, "multiply every odometry factor's information by this")
      ->check(CLI::PositiveNumber);
  app.add_option("--range-scale", range_scale, "multiply every range factor's information by this")
      ->check(CLI::PositiveNumber);
  app.add_flag("--no-ranges", no_ranges, "re-solve without the range factors");
  app.add_flag("--no-inter", no_inter, "re-solve without the inter-robot loops");
  app.add_option("--bias-sigma", bias_sigma, "prior sigma (m) of each robot pair's range bias in the re-solve (0: none)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--vce", vce_rounds,
                 "after the re-solve, this many rounds of variance-component estimation, each re-scaling the "
                 "classes of --vce-classes and solving again")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--vce-classes", vce_classes,
                 "classes whose noise --vce estimates (default: odometry loops, as the server does); "
                 "odometry_per_robot splits the odometry by robot")
      ->check(CLI::IsMember({"odometry", "odometry_per_robot", "loops", "ranges"}));
  CLI11_PARSE(app, argc, argv);

  return bench::run_and_print("graph-check", [&]() -> nlohmann::json {
    std::map<std::uint16_t, std::size_t> trajectory_of;
    const auto keyframes = read_keyframes(server + "/keyframes.csv", trajectory_of);
    std::map<std::uint16_t, backend::StampedTrajectory> gt;
    for (const auto& [robot, id] : trajectory_of) {
      const io::Trajectory t = io::read_tum(gt_dir + "/robot_" + std::to_string(robot) + ".tum");
      for (std::size_t i = 0; i < t.size(); ++i) gt[robot].push_back({t.stamps[i], t.poses[i]});
    }
    const io::G2oGraph g2o = io::read_g2o(server + "/graph.g2o");

    backend::PoseGraph graph;
    std::map<Key, Eigen::Isometry3d> truth;
    for (const auto& v : g2o.vertices) {
      const auto it = keyframes.find(v.id);
      if (it == keyframes.end()) throw std::runtime_error("vertex " + std::to_string(v.id) + " is not in keyframes.csv");
      graph.insert(v.id, v.pose);
      truth[v.id] = truth_at(gt.at(it->second.robot), it->second.stamp);
    }
    for (const Key k : g2o.fixed) graph.fix(k);
    const double ate_file = joint_ate(graph, truth);
    std::map<std::uint32_t, std::uint16_t> robot_of;
    for (const auto& [robot, trajectory] : trajectory_of) robot_of[static_cast<std::uint32_t>(trajectory)] = robot;
    const nlohmann::json ate_file_by_robot = ate_by_trajectory(graph, truth, robot_of);

    // Each factor's error at the true poses, by class.
    std::map<std::string, ClassStats> stats;
    std::map<backend::FactorId, std::string> group_name;  // --vce class of each re-solved factor
    auto has = [&](const char* c) { return std::find(vce_classes.begin(), vce_classes.end(), c) != vce_classes.end(); };
    // A factor's --vce class by its class here ("" : taken as stated).
    auto vce_group = [&](const std::string& cls, std::uint16_t robot) -> std::string {
      if (cls == "odometry")
        return has("odometry_per_robot") ? "odometry_" + std::to_string(robot) : has("odometry") ? "odometry" : "";
      if (cls == "range") return has("ranges") ? "ranges" : "";
      return has("loops") ? "loops" : "";
    };
    std::map<std::set<Key>, bool> consecutive;  // (a, b) adjacent in one trajectory
    for (auto it = truth.begin(); it != truth.end(); ++it) {
      const auto next = std::next(it);
      if (next != truth.end() && (next->first >> 32) == (it->first >> 32)) consecutive[{it->first, next->first}] = true;
    }
    for (const auto& e : g2o.edges) {
      const bool same = (e.from >> 32) == (e.to >> 32);
      const std::string cls = consecutive.count({e.from, e.to}) ? "odometry" : same ? "intra_loop" : "inter_loop";
      backend::BetweenFactor f{e.from, e.to, e.measurement, e.information};
      const geometry::Vector6d err = f.error(truth.at(e.from), truth.at(e.to));
      ClassStats& s = stats[cls];
      s.nees.push_back(err.dot(e.information * err) / 6.0);
      s.translation_error.push_back(err.tail<3>().norm());
      s.rotation_error_deg.push_back(err.head<3>().norm() * 180.0 / M_PI);
      if (err.tail<3>().norm() > kFalseLoopMetres || s.rotation_error_deg.back() > kFalseLoopDegrees) ++s.false_loops;
      const geometry::Matrix6d cov = e.information.inverse();
      s.stated_sigma_m.push_back(std::sqrt(cov.bottomRightCorner<3, 3>().trace() / 3.0));
      const double scale = cls == "odometry" ? odometry_scale : loop_scale;
      if (cls == "inter_loop" && no_inter) continue;
      const auto id = graph.add(backend::BetweenFactor{e.from, e.to, e.measurement, scale * e.information}, cls != "inter_loop");
      group_name[id] = vce_group(cls, keyframes.at(e.from).robot);
    }

    // Ranges: residual at the true poses, per robot pair (a constant per pair is a bias).
    std::map<std::string, std::vector<double>> by_pair;
    std::map<std::string, double> estimated_bias;  // the server's, from the file's bias column
    std::map<std::string, Key> bias_keys;
    ClassStats& rs = stats["range"];
    std::ifstream rin(server + "/ranges.csv");
    std::string line;
    std::getline(rin, line);
    const backend::SwarmMapperConfig mapper;  // the sigmas are not in the file
    const double range_variance = mapper.range_sigma * mapper.range_sigma;
    while (std::getline(rin, line)) {
      const auto f = split_csv(line);
      if (f.size() < 13 || std::stod(f[12]) <= 0.0) continue;
      const auto ra = static_cast<std::uint16_t>(std::stoul(f[0])), rb = static_cast<std::uint16_t>(std::stoul(f[2]));
      const Key a = (static_cast<Key>(trajectory_of.at(ra)) << 32) | std::stoul(f[1]);
      const Key b = (static_cast<Key>(trajectory_of.at(rb)) << 32) | std::stoul(f[3]);
      backend::RangeFactor r{a, b, std::stod(f[4]), range_variance / range_scale,
                             Eigen::Vector3d(std::stod(f[5]), std::stod(f[6]), std::stod(f[7])),
                             Eigen::Vector3d(std::stod(f[8]), std::stod(f[9]), std::stod(f[10])), std::nullopt};
      // At the truth and with no bias, the residual is minus the pair's bias and the noise.
      const double e = r.error(truth.at(a), truth.at(b));
      rs.nees.push_back(e * e / range_variance);
      rs.translation_error.push_back(std::abs(e));
      const std::string pair = std::to_string(std::min(ra, rb)) + "-" + std::to_string(std::max(ra, rb));
      by_pair[pair].push_back(e);
      if (f.size() >= 14) estimated_bias[pair] = std::stod(f[13]);
      if (no_ranges) continue;
      if (bias_sigma > 0.0) {  // the resolve estimates each pair's bias, like the server
        const auto [it, first] = bias_keys.emplace(pair, static_cast<Key>(bias_keys.size()));
        if (first) graph.add_scalar_with_prior(it->second, 0.0, bias_sigma * bias_sigma);
        r.bias = it->second;
      }
      group_name[graph.add(r)] = vce_group("range", ra);
    }
    nlohmann::json pairs;
    for (const auto& [pair, v] : by_pair) {
      double mean = 0.0, sq = 0.0;
      for (const double e : v) mean += e;
      mean /= static_cast<double>(v.size());
      for (const double e : v) sq += (e - mean) * (e - mean);
      pairs[pair] = {{"count", v.size()}, {"mean_m", mean}, {"std_m", std::sqrt(sq / static_cast<double>(v.size()))}};
      if (estimated_bias.count(pair)) pairs[pair]["estimated_bias_m"] = estimated_bias.at(pair);
    }

    const backend::OptimizationSummary s = backend::optimize(graph);
    const double ate_resolved = joint_ate(graph, truth);

    nlohmann::json vce = nlohmann::json::array();
    std::vector<std::string> names;  // --vce classes present, by group index
    for (const auto& [id, name] : group_name)
      if (!name.empty() && std::find(names.begin(), names.end(), name) == names.end()) names.push_back(name);
    auto group_of = [&](backend::FactorId id) {
      const auto it = group_name.find(id);
      if (it == group_name.end() || it->second.empty()) return -1;
      return static_cast<int>(std::find(names.begin(), names.end(), it->second) - names.begin());
    };
    std::vector<double> total_scale(names.size(), 1.0);
    for (int round = 0; round < vce_rounds; ++round) {
      const auto components = backend::estimate_variance_components(graph, group_of, static_cast<int>(names.size()));
      nlohmann::json r;
      for (std::size_t g = 0; g < names.size(); ++g) {
        const auto& c = components[g];
        total_scale[g] /= c.variance_factor();
        r["classes"][names[g]] = {{"factors", c.factors}, {"chi2", c.chi2}, {"redundancy", c.redundancy},
                                  {"variance_factor", c.variance_factor()}, {"information_scale", total_scale[g]}};
      }
      for (const auto& [id, name] : group_name)
        if (const int g = group_of(id); g >= 0)
          graph.scale_information(id, 1.0 / components[static_cast<std::size_t>(g)].variance_factor());
      backend::optimize(graph);
      r["ate_m"] = joint_ate(graph, truth);
      vce.push_back(r);
    }

    nlohmann::json out;
    for (const auto& [cls, st] : stats) out["factors"][cls] = st.json();
    out["range_residual_at_truth_by_pair"] = pairs;
    out["ate_file_m"] = ate_file;
    out["ate_resolved_m"] = ate_resolved;
    out["ate_file_by_robot_m"] = ate_file_by_robot;
    out["ate_resolved_by_robot_m"] = ate_by_trajectory(graph, truth, robot_of);
    if (vce_rounds > 0) out["vce"] = vce;
    out["resolve"] = {{"loop_scale", loop_scale}, {"odometry_scale", odometry_scale}, {"range_scale", range_scale},
                      {"ranges", !no_ranges}, {"bias_sigma", bias_sigma}, {"inter_loops", !no_inter}, {"message", s.message}};
    return out;
  });
}

}  // namespace

COLRIO_BENCH_COMMAND("graph-check", "a mission's pose graph against truth (--server DIR --gt DIR [--loop-scale S])",
                     run_graph_check);
