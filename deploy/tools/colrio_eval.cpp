// colrio_eval: absolute and relative trajectory error of one robot or a swarm against ground truth.
//
//   colrio_eval --gt FILE|DIR --est FILE|DIR [--format auto|tum|kitti] [--align se3|sim3|none]
//               [--match auto|time|index] [--joint] [--json FILE] [--plot FILE.svg]
//
// A directory holds one trajectory per robot; files are paired by name without extension
// (gt/robot_0.tum with est/robot_0.tum). Prints a table; --json writes the figures, --plot an SVG with
// a top view of every robot and the error over time.
#include "colrio/eval/evaluation.hpp"
#include "colrio/eval/evaluation_plot.hpp"
#include "colrio/eval/svg_plot.hpp"
#include "colrio/io/trajectory.hpp"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

namespace fs = std::filesystem;
using namespace colrio;
using json = nlohmann::ordered_json;  // keys in the order written: the headline figures first

namespace {

enum class Format { tum, kitti };

/// The format of a trajectory file from its first data line: 8 fields TUM, 12 KITTI.
Format detect_format(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": cannot open for reading");
  std::string line;
  std::size_t line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    line = line.substr(0, line.find('#'));
    std::istringstream fields(line);
    std::size_t count = 0;
    for (std::string field; fields >> field;) ++count;
    if (count == 0) continue;
    if (count == 8) return Format::tum;
    if (count == 12) return Format::kitti;
    throw std::runtime_error(path.string() + ":" + std::to_string(line_number) + ": " + std::to_string(count) +
                             " fields, neither TUM (8) nor KITTI (12); use --format to say which it is");
  }
  throw std::runtime_error(path.string() + ": no poses");
}

io::Trajectory read_trajectory(const fs::path& path, const std::string& format) {
  const Format f = format == "tum" ? Format::tum : format == "kitti" ? Format::kitti : detect_format(path);
  return f == Format::tum ? io::read_tum(path.string()) : io::read_kitti(path.string());
}

/// Orders robot_2 before robot_10: digit runs compare as numbers.
bool natural_less(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit(static_cast<unsigned char>(a[i])) && std::isdigit(static_cast<unsigned char>(b[j]))) {
      std::size_t i_end = i, j_end = j;
      while (i_end < a.size() && std::isdigit(static_cast<unsigned char>(a[i_end]))) ++i_end;
      while (j_end < b.size() && std::isdigit(static_cast<unsigned char>(b[j_end]))) ++j_end;
      std::string x = a.substr(i, i_end - i), y = b.substr(j, j_end - j);
      x.erase(0, std::min(x.find_first_not_of('0'), x.size()));
      y.erase(0, std::min(y.find_first_not_of('0'), y.size()));
      if (x.size() != y.size()) return x.size() < y.size();
      if (x != y) return x < y;
      i = i_end;
      j = j_end;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

/// Trajectory files of a directory by name without extension; hidden files are skipped.
std::map<std::string, fs::path> trajectory_files(const fs::path& dir) {
  std::map<std::string, fs::path> files;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    const std::string name = entry.path().filename().string();
    if (name.empty() || name[0] == '.') continue;
    const std::string stem = entry.path().stem().string();
    const auto [it, inserted] = files.emplace(stem, entry.path());
    if (!inserted) {
      throw std::runtime_error(dir.string() + ": two trajectories named '" + stem + "': " +
                               it->second.filename().string() + " and " + name);
    }
  }
  return files;
}

struct Inputs {
  std::vector<eval::RobotTrajectories> robots;
  std::vector<std::pair<fs::path, fs::path>> files;  // gt, est per robot
  std::vector<std::string> missing_estimates;       // ground truth without an estimate
};

Inputs load_inputs(const fs::path& gt, const fs::path& est, const std::string& format) {
  if (!fs::exists(gt)) throw std::runtime_error(gt.string() + ": no such file or directory");
  if (!fs::exists(est)) throw std::runtime_error(est.string() + ": no such file or directory");
  std::vector<std::tuple<std::string, fs::path, fs::path>> pairs;
  Inputs inputs;
  if (fs::is_directory(gt) != fs::is_directory(est)) {
    throw std::runtime_error("--gt and --est must both be files or both be directories");
  }
  if (!fs::is_directory(gt)) {
    pairs.emplace_back(est.stem().string(), gt, est);
  } else {
    const auto gt_files = trajectory_files(gt);
    const auto est_files = trajectory_files(est);
    std::vector<std::string> orphans;
    for (const auto& [name, path] : est_files) {
      const auto match = gt_files.find(name);
      if (match == gt_files.end()) {
        orphans.push_back(path.filename().string());
      } else {
        pairs.emplace_back(name, match->second, path);
      }
    }
    if (!orphans.empty()) {
      std::string list;
      for (const std::string& o : orphans) list += (list.empty() ? "" : ", ") + o;
      throw std::runtime_error("no ground truth in " + gt.string() + " for the estimate(s) " + list +
                               " (files are paired by name without extension)");
    }
    for (const auto& [name, path] : gt_files) {
      if (!est_files.count(name)) inputs.missing_estimates.push_back(name);
    }
    if (pairs.empty()) throw std::runtime_error(est.string() + ": no trajectory files");
    std::sort(pairs.begin(), pairs.end(),
              [](const auto& a, const auto& b) { return natural_less(std::get<0>(a), std::get<0>(b)); });
  }
  for (const auto& [name, gt_path, est_path] : pairs) {
    eval::RobotTrajectories robot;
    robot.name = name;
    robot.gt = read_trajectory(gt_path, format);
    robot.est = read_trajectory(est_path, format);
    inputs.robots.push_back(std::move(robot));
    inputs.files.emplace_back(gt_path, est_path);
  }
  return inputs;
}

json statistics_json(const eval::ErrorStatistics& s) {
  return {{"rmse", s.rmse}, {"mean", s.mean}, {"median", s.median}, {"std", s.stddev},
          {"min", s.min},   {"max", s.max},   {"sse", s.sse},       {"count", s.count}};
}

json alignment_json(const eval::Similarity3& a) {
  json rotation = json::array();
  for (int r = 0; r < 3; ++r) rotation.push_back({a.rotation(r, 0), a.rotation(r, 1), a.rotation(r, 2)});
  return {{"rotation", rotation},
          {"translation", {a.translation.x(), a.translation.y(), a.translation.z()}},
          {"scale", a.scale}};
}

json report_json(const Inputs& inputs, const eval::Evaluation& evaluation, const eval::EvaluationOptions& options) {
  json report = statistics_json(evaluation.ape);
  report["scope"] = evaluation.joint ? "joint" : (evaluation.robots.size() > 1 ? "per_robot_pooled" : "single");
  report["alignment"] = eval::to_string(options.alignment);
  report["matching"] = eval::to_string(options.matching);
  if (options.matching == eval::Matching::time) report["max_time_difference_s"] = options.max_time_difference;
  if (evaluation.joint_alignment) report["joint_alignment"] = alignment_json(*evaluation.joint_alignment);
  json robots = json::object();
  for (std::size_t i = 0; i < evaluation.robots.size(); ++i) {
    const eval::RobotEvaluation& r = evaluation.robots[i];
    json entry = statistics_json(r.ape);
    entry["gt_file"] = inputs.files[i].first.string();
    entry["est_file"] = inputs.files[i].second.string();
    entry["gt_poses"] = r.gt_poses;
    entry["est_poses"] = r.est_poses;
    entry["matched"] = r.association.size();
    entry["alignment"] = alignment_json(r.alignment);
    entry["own_alignment"] = r.own_ape ? statistics_json(*r.own_ape) : json(nullptr);
    entry["ape_rotation_deg"] = statistics_json(r.ape_rotation_deg);
    entry["rpe"] = {{"delta", options.rpe.delta},
                    {"unit", eval::to_string(options.rpe.unit)},
                    {"translation", r.rpe_translation ? statistics_json(*r.rpe_translation) : json(nullptr)},
                    {"rotation_deg", r.rpe_rotation_deg ? statistics_json(*r.rpe_rotation_deg) : json(nullptr)}};
    entry["drift"] = {{"segment_lengths_m", options.drift.segment_lengths},
                      {"translation_percent", r.drift.translation_percent},
                      {"rotation_deg_per_m", r.drift.rotation_deg_per_m},
                      {"segments", r.drift.segments}};
    robots[r.name] = entry;
  }
  report["robots"] = robots;
  report["missing_estimates"] = inputs.missing_estimates;
  return report;
}

void print_table(std::ostream& out, const eval::Evaluation& evaluation, const eval::EvaluationOptions& options) {
  char line[256];
  std::snprintf(line, sizeof(line), "%-16s %8s %9s %9s %9s %9s %9s %9s %9s\n", "robot", "matched", "rmse[m]",
                "mean", "median", "std", "max", "rpe_t[m]", "drift[%]");
  out << "APE translation, " << eval::to_string(options.alignment) << " alignment ("
      << (evaluation.joint ? "joint" : "per robot") << "), matched by " << eval::to_string(options.matching) << "\n"
      << line;
  for (const eval::RobotEvaluation& r : evaluation.robots) {
    std::snprintf(line, sizeof(line), "%-16s %8zu %9.4f %9.4f %9.4f %9.4f %9.4f %9.4f %9.3f\n", r.name.c_str(),
                  r.association.size(), r.ape.rmse, r.ape.mean, r.ape.median, r.ape.stddev, r.ape.max,
                  r.rpe_translation ? r.rpe_translation->rmse : std::nan(""), r.drift.translation_percent);
    out << line;
  }
  if (evaluation.robots.size() > 1) {
    const eval::ErrorStatistics& s = evaluation.ape;
    std::snprintf(line, sizeof(line), "%-16s %8zu %9.4f %9.4f %9.4f %9.4f %9.4f\n",
                  evaluation.joint ? "swarm (joint)" : "all (pooled)", s.count, s.rmse, s.mean, s.median, s.stddev,
                  s.max);
    out << line;
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"colrio_eval: absolute (APE) and relative (RPE) trajectory error against ground truth, for one "
               "robot or a swarm. A directory holds one trajectory per robot, paired by file name without "
               "extension."};
  std::string gt_path, est_path, format = "auto", align = "se3", match = "auto", json_path, plot_path;
  std::string rpe_unit = "frames";
  bool joint = false;
  eval::EvaluationOptions options;
  app.add_option("--gt", gt_path, "ground truth: a trajectory file or a directory of them")->required();
  app.add_option("--est", est_path, "estimate: a trajectory file or a directory of them")->required();
  app.add_option("--format", format, "trajectory format; auto: from the field count of the first line")
      ->check(CLI::IsMember({"auto", "tum", "kitti"}))
      ->capture_default_str();
  app.add_option("--align", align, "alignment fitted before errors are measured (Umeyama)")
      ->check(CLI::IsMember({"se3", "sim3", "none"}))
      ->capture_default_str();
  app.add_option("--match", match, "pair poses by timestamp or by line; auto: time when both files have stamps")
      ->check(CLI::IsMember({"auto", "time", "index"}))
      ->capture_default_str();
  app.add_option("--max-diff", options.max_time_difference, "largest timestamp difference of a pair, seconds")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_flag("--joint", joint,
               "one alignment for all robots together (the swarm figure: do the robots agree with each other?)");
  app.add_option("--rpe-delta", options.rpe.delta, "RPE step between the two poses of a pair")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--rpe-unit", rpe_unit, "unit of --rpe-delta")
      ->check(CLI::IsMember({"frames", "m"}))
      ->capture_default_str();
  app.add_option("--drift-lengths", options.drift.segment_lengths,
                 "segment lengths in metres for the KITTI-style drift (KITTI: 100 200 ... 800)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--json", json_path, "write the figures as JSON to this file ('-': standard output)");
  app.add_option("--plot", plot_path, "write an SVG: top view of every robot against truth, error over time");
  CLI11_PARSE(app, argc, argv);

  try {
    options.alignment = eval::parse_alignment_kind(align);
    options.rpe.unit = eval::parse_delta_unit(rpe_unit);
    options.joint = joint;
    const Inputs inputs = load_inputs(gt_path, est_path, format);
    if (match == "auto") {
      const bool stamped = std::all_of(inputs.robots.begin(), inputs.robots.end(), [](const auto& r) {
        return r.gt.has_stamps() && r.est.has_stamps();
      });
      options.matching = stamped ? eval::Matching::time : eval::Matching::index;
    } else {
      options.matching = eval::parse_matching(match);
    }
    for (const std::string& name : inputs.missing_estimates) {
      std::cerr << "colrio_eval: warning: ground truth '" << name << "' in " << gt_path
                << " has no estimate; it is left out\n";
    }

    const eval::Evaluation evaluation = eval::evaluate(inputs.robots, options);
    print_table(json_path == "-" ? std::cerr : std::cout, evaluation, options);

    if (!json_path.empty()) {
      const std::string text = report_json(inputs, evaluation, options).dump(2) + "\n";
      if (json_path == "-") {
        std::cout << text;
      } else {
        std::ofstream out(json_path, std::ios::trunc);
        out << text;
        out.close();
        if (!out) throw std::runtime_error(json_path + ": cannot write");
      }
    }
    if (!plot_path.empty()) eval::write_svg(plot_path, eval::evaluation_plots(inputs.robots, evaluation));
  } catch (const std::exception& e) {
    std::cerr << "colrio_eval: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
