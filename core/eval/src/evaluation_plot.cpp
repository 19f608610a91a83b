#include "colrio/eval/evaluation_plot.hpp"

#include <algorithm>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace colrio::eval {

namespace {

/// The two world axes along which the ground truth spreads most, in increasing index order: x-y for
/// robots with z up, x-z for KITTI's camera frame (y down).
std::pair<int, int> ground_plane(const std::vector<RobotTrajectories>& robots) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (const RobotTrajectories& r : robots) {
    for (const Eigen::Isometry3d& pose : r.gt.poses) {
      lo = lo.cwiseMin(pose.translation());
      hi = hi.cwiseMax(pose.translation());
    }
  }
  if (!(lo.array() <= hi.array()).all()) return {0, 1};
  const Eigen::Vector3d extent = hi - lo;
  int flat = 2;  // the axis of least spread is left out; ties keep x-y
  if (extent.x() < extent(flat)) flat = 0;
  if (extent.y() < extent(flat)) flat = 1;
  if (flat == 0) return {1, 2};
  if (flat == 1) return {0, 2};
  return {0, 1};
}

Series top_view(const std::string& label, const std::vector<Eigen::Isometry3d>& poses, const Similarity3& moved_by,
                std::pair<int, int> axes) {
  Series s;
  s.label = label;
  s.x.reserve(poses.size());
  s.y.reserve(poses.size());
  for (const Eigen::Isometry3d& pose : poses) {
    const Eigen::Vector3d p = moved_by.apply(Eigen::Vector3d(pose.translation()));
    s.x.push_back(p(axes.first));
    s.y.push_back(p(axes.second));
  }
  return s;
}

}  // namespace

std::vector<LinePlot> evaluation_plots(const std::vector<RobotTrajectories>& robots, const Evaluation& evaluation) {
  if (robots.size() != evaluation.robots.size()) {
    throw std::invalid_argument("evaluation_plots: " + std::to_string(robots.size()) + " inputs for " +
                                std::to_string(evaluation.robots.size()) + " evaluated robots");
  }
  const std::string scope = evaluation.joint ? "joint alignment" : "per-robot alignment";
  const std::pair<int, int> axes = ground_plane(robots);
  const char* const axis_names[] = {"x", "y", "z"};
  LinePlot map;
  map.title = "Trajectories, top view (" + scope + ")";
  map.x_label = std::string(axis_names[axes.first]) + " [m]";
  map.y_label = std::string(axis_names[axes.second]) + " [m]";
  map.equal_aspect = true;
  LinePlot error;
  error.title = "Translation error (APE)";
  error.y_label = "error [m]";
  error.y_from_zero = true;

  bool stamped = true;
  double t0 = std::numeric_limits<double>::infinity();
  for (const RobotEvaluation& r : evaluation.robots) {
    stamped = stamped && !r.pairs.stamps.empty();
    if (!r.pairs.stamps.empty()) t0 = std::min(t0, r.pairs.stamps.front());
  }
  error.x_label = stamped ? "time [s]" : "pose index";

  for (std::size_t i = 0; i < robots.size(); ++i) {
    const RobotEvaluation& r = evaluation.robots[i];
    const std::string colour = palette_colour(i);
    Series truth = top_view(r.name + " truth", robots[i].gt.poses, Similarity3{}, axes);
    truth.colour = colour;
    truth.dashed = true;
    truth.width = 1.0;
    Series estimate = top_view(r.name + " estimate", robots[i].est.poses, r.alignment, axes);
    estimate.colour = colour;
    map.series.push_back(std::move(truth));
    map.series.push_back(std::move(estimate));

    Series e;
    char rmse[32];
    std::snprintf(rmse, sizeof(rmse), "%.3f", r.ape.rmse);
    e.label = r.name + " (rmse " + rmse + " m)";
    e.colour = colour;
    e.y = r.ape_errors;
    e.x.resize(e.y.size());
    for (std::size_t k = 0; k < e.x.size(); ++k) {
      e.x[k] = stamped ? r.pairs.stamps[k] - t0 : static_cast<double>(r.association.est[k]);
    }
    error.series.push_back(std::move(e));
  }
  return {map, error};
}

}  // namespace colrio::eval
