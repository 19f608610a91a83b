#include "colrio/backend/height_levelling.hpp"

#include <cmath>
#include <cstdio>

#include <Eigen/Geometry>

namespace colrio::backend {

namespace {

void merge_groups(std::size_t from, std::size_t into, TrajectoryBook& book) {
  for (auto& t : book)
    if (t->height_group == from) t->height_group = into;
}

/// Keyframes of the aligned trajectories in `group`.
std::size_t group_keyframes(std::size_t group, const TrajectoryBook& book) {
  std::size_t n = 0;
  for (const auto& t : book)
    if (t->aligned && t->height_group == group) n += t->indices.size();
  return n;
}

}  // namespace

void assign_height_group(Trajectory& joined, const std::vector<std::size_t>& measured_against, TrajectoryBook& book) {
  joined.height_group = joined.id;
  for (const std::size_t id : measured_against) merge_groups(book[id].height_group, joined.height_group, book);
}

std::optional<HeightLevelling> level_heights(const LoopMeasurement& loop, std::size_t world_root,
                                             const SwarmMapperConfig& config, TrajectoryBook& book, PoseGraph& graph) {
  const Trajectory& ta = book.of(loop.a);
  const Trajectory& tb = book.of(loop.b);
  const std::size_t ga = ta.height_group, gb = tb.height_group;
  if (ga == gb || !ta.aligned || !tb.aligned) return std::nullopt;
  // Where the loop puts b, against where the graph has it, in the world frame.
  const Eigen::Isometry3d& b = graph.pose(loop.b);
  const Eigen::Isometry3d b_by_loop = graph.pose(loop.a) * loop.a_T_b;
  const Eigen::Vector3d d = b_by_loop.translation() - b.translation();
  const double horizontal = std::hypot(d.x(), d.y());
  const double rotation = Eigen::AngleAxisd(b.linear().transpose() * b_by_loop.linear()).angle();
  char figures[160];
  std::snprintf(figures, sizeof figures, "off the estimate by %.3f m vertically, %.3f m horizontally, %.4f rad",
                d.z(), horizontal, rotation);
  HeightLevelling out;
  const std::string pair = "robots " + std::to_string(ta.robot) + " and " + std::to_string(tb.robot);
  if (!(horizontal <= config.height_levelling_gate_m && rotation <= config.height_levelling_gate_rad)) {
    out.summary = "height levelling: loop between " + pair + " " + figures + ": outside the gate, groups kept apart";
    return out;
  }
  const auto root_group = world_root < book.size() ? std::optional<std::size_t>(book[world_root].height_group) : std::nullopt;
  const bool move_b = gb != root_group && (ga == root_group || group_keyframes(gb, book) <= group_keyframes(ga, book));
  const std::size_t moved = move_b ? gb : ga;
  out.shift_m = move_b ? d.z() : -d.z();
  for (const auto& t : book) {
    if (!t->aligned || t->height_group != moved) continue;
    for (std::size_t i = 0; i < t->indices.size(); ++i) {
      Eigen::Isometry3d pose = graph.pose(t->key_at(i));
      pose.translation().z() += out.shift_m;
      graph.set_pose(t->key_at(i), pose);
    }
  }
  merge_groups(moved, move_b ? ga : gb, book);
  out.summary = "height levelling: loop between " + pair + " " + figures + ": robot " +
                std::to_string(move_b ? tb.robot : ta.robot) + "'s height group shifted by " +
                std::to_string(out.shift_m) + " m";
  return out;
}

}  // namespace colrio::backend
