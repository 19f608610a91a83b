#pragma once
// The back end's outputs, the same from the live server and from a replay of its journal.
#include <string>

#include <nlohmann/json.hpp>

#include "backend_feed.hpp"

namespace colrio::server {

/// The merged map's file: map.pcd in binary PCD by core/io's writer, or through pcl::io
/// (core/pcl_interop) map.pcd in binary-compressed PCD or map.ply in binary PLY.
enum class MapFormat { kPcd, kPcdCompressed, kPly };
inline constexpr const char* kMapFormats = "pcd | pcd-compressed | ply";
/// "pcd", "pcd-compressed" or "ply"; throws std::invalid_argument naming the accepted ones.
MapFormat parse_map_format(const std::string& name);

/// Writes robot_<id>.tum (one per robot that sent a keyframe: every session's keyframes, world
/// frame when aligned, in time order), graph.g2o, ranges.csv and the map (voxels of map_voxel_m)
/// to out_dir, logging what cannot be written, and returns summary.json's "backend" and "robots"
/// members (per robot: keyframes, sessions, aligned, ranges).
nlohmann::json write_mapper_outputs(const BackendFeed& feed, const std::string& out_dir, double map_voxel_m,
                                    MapFormat map_format = MapFormat::kPcd);

}  // namespace colrio::server
