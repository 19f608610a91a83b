#include "backend_outputs.hpp"

#include <algorithm>
#include <numeric>
#include <stdexcept>

#include <spdlog/spdlog.h>

#include <colrio/io/pcd.hpp>
#include <colrio/io/trajectory.hpp>
#include <colrio/pcl_interop/pcl_cloud.hpp>

namespace colrio::server {

namespace {

nlohmann::json backend_json(const backend::SwarmMapper& mapper, const FedInput& fed) {
  const auto& mc = mapper.counters();
  nlohmann::json odometry_scales = nlohmann::json::object();  // robot id -> scale
  for (const auto& [robot, scale] : mc.odometry_information_scale) odometry_scales[std::to_string(robot)] = scale;
  nlohmann::json b = {{"loops",
                       {{"candidates", mc.candidates},
                        {"verified", mc.verified},
                        {"skipped_near_loop", mc.skipped_near_loop},
                        {"verification_rejections", mc.verification_rejections},
                        {"intra_accepted", mc.intra_accepted},
                        {"intra_rejected", mc.intra_rejected},
                        {"inter_accepted", mc.inter_accepted},
                        {"inter_rejected", mc.inter_rejected},
                        {"inter_waiting", mc.inter_waiting},
                        {"gnc_outliers", mc.gnc_loop_outliers}}},
                      {"ranges",
                       {{"received", mc.ranges_received},
                        {"added", mc.ranges_added},
                        {"likely_nlos", mc.ranges_likely_nlos},
                        {"too_short", mc.ranges_too_short},
                        {"inconsistent", mc.ranges_inconsistent},
                        {"untested", mc.ranges_untested},
                        {"invalid", mc.ranges_invalid},
                        {"gated", mc.ranges_gated},
                        {"thinned", mc.ranges_thinned},
                        {"unsampled", mc.ranges_unsampled},
                        {"unplaceable", mc.ranges_unplaceable},
                        {"waiting", mc.ranges_waiting},
                        {"waiting_for_alignment", mc.ranges_waiting_for_alignment},
                        {"gnc_outliers", mc.gnc_range_outliers}}},
                      {"keyframes_without_descriptor", mc.keyframes_without_descriptor},
                      // Keyframes whose cloud had not come by the end, and clouds taken after their keyframe.
                      {"keyframes_awaiting_cloud", mc.keyframes_awaiting_cloud},
                      {"clouds_late", mc.clouds_late},
                      {"alignments", mc.alignments},
                      {"range_alignments", mc.range_alignments},
                      {"range_guided_alignments", mc.range_guided_alignments},
                      {"height_levellings", mc.height_levellings},
                      {"alignments_vetoed_by_ranges", mc.alignments_vetoed_by_ranges},
                      {"world_moves", mc.world_moves},
                      {"range_alignment_attempts", mc.range_alignment_attempts},
                      {"updates", fed.updates},
                      {"solves", mc.solves},
                      {"whole_graph_solves", mc.whole_graph_solves},
                      {"marginals_failed", mc.marginals_failed},
                      {"odometry_information_scale", odometry_scales},
                      {"loop_information_scale", mc.loop_information_scale},
                      {"noise_calibration_failures", mc.noise_calibration_failures}};
  nlohmann::json biases = nlohmann::json::object();  // "a-b": metres, what a range of the pair reads too long
  for (const auto& [pair, bias] : mapper.range_biases())
    biases[std::to_string(pair.first) + "-" + std::to_string(pair.second)] = bias;
  b["ranges"]["biases_m"] = biases;
  return b;
}

/// Every keyframe of every session of `robot`, in time order (stable for equal stamps).
io::Trajectory robot_trajectory(const std::vector<backend::TrajectoryEstimate>& estimates, std::uint16_t robot) {
  io::Trajectory all;
  for (const auto& e : estimates) {
    if (e.robot != robot) continue;
    all.stamps.insert(all.stamps.end(), e.stamps.begin(), e.stamps.end());
    all.poses.insert(all.poses.end(), e.world_T_body.begin(), e.world_T_body.end());
  }
  std::vector<std::size_t> order(all.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return all.stamps[a] < all.stamps[b]; });
  io::Trajectory sorted;
  for (const auto i : order) {
    sorted.stamps.push_back(all.stamps[i]);
    sorted.poses.push_back(all.poses[i]);
  }
  return sorted;
}

}  // namespace

MapFormat parse_map_format(const std::string& name) {
  if (name == "pcd") return MapFormat::kPcd;
  if (name == "pcd-compressed") return MapFormat::kPcdCompressed;
  if (name == "ply") return MapFormat::kPly;
  throw std::invalid_argument("map format '" + name + "' is not one of " + kMapFormats);
}

nlohmann::json write_mapper_outputs(const BackendFeed& feed, const std::string& out_dir, double map_voxel_m,
                                    MapFormat map_format) {
  const backend::SwarmMapper& mapper = feed.mapper();
  const auto estimates = mapper.estimates();
  nlohmann::json robots = nlohmann::json::object();
  for (const auto& [id, fed] : feed.fed().robots) {
    if (fed.keyframes == 0) continue;  // ranges only: no trajectory
    nlohmann::json sessions = nlohmann::json::array();
    bool aligned = true;
    for (const auto& e : estimates) {
      if (e.robot != id) continue;
      sessions.push_back({{"session_id", e.session}, {"keyframes", e.indices.size()}, {"aligned", e.aligned}});
      aligned = aligned && e.aligned;
    }
    const std::string path = out_dir + "/robot_" + std::to_string(id) + ".tum";
    try {
      io::write_tum(path, robot_trajectory(estimates, id));
    } catch (const std::exception& e) {
      spdlog::error("cannot write trajectory '{}': {}", path, e.what());
    }
    robots[std::to_string(id)] = {
        {"keyframes", fed.keyframes}, {"sessions", sessions}, {"aligned", aligned}, {"ranges", fed.ranges}};
  }
  try {
    mapper.write_g2o(out_dir + "/graph.g2o");
    mapper.write_ranges_csv(out_dir + "/ranges.csv");
    const geometry::PointCloud map = mapper.merged_map(map_voxel_m);
    switch (map_format) {
      case MapFormat::kPcd: io::write_pcd(out_dir + "/map.pcd", map); break;
      case MapFormat::kPcdCompressed:
        pcl_interop::write_pcl_map(out_dir + "/map.pcd", map, pcl_interop::MapFormat::kPcdBinaryCompressed);
        break;
      case MapFormat::kPly: pcl_interop::write_pcl_map(out_dir + "/map.ply", map, pcl_interop::MapFormat::kPlyBinary); break;
    }
  } catch (const std::exception& e) {
    spdlog::error("cannot write the graph or the map: {}", e.what());
  }
  return {{"backend", backend_json(mapper, feed.fed())}, {"robots", robots}};
}

}  // namespace colrio::server
