#include "colrio/pcl_interop/pcl_cloud.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <exception>
#include <stdexcept>

#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

namespace colrio::pcl_interop {
namespace {

bool finite(const pcl::PointXYZI& p) {
  return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z);
}

std::string lower_extension(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  const std::size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return {};
  std::string ext = path.substr(dot);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext;
}

MapFormat resolve(const std::string& path, MapFormat format) {
  if (format != MapFormat::kByExtension) return format;
  const std::string ext = lower_extension(path);
  if (ext == ".pcd") return MapFormat::kPcdBinaryCompressed;
  if (ext == ".ply") return MapFormat::kPlyBinary;
  throw std::invalid_argument(path + ": unknown map format '" + ext + "' (expected .pcd or .ply)");
}

}  // namespace

pcl::PointCloud<pcl::PointXYZI> to_pcl(const geometry::PointCloud& cloud) {
  if (cloud.has_intensity() && cloud.intensity.size() != cloud.size())
    throw std::invalid_argument("to_pcl: " + std::to_string(cloud.intensity.size()) + " intensities for " +
                                std::to_string(cloud.size()) + " points");
  pcl::PointCloud<pcl::PointXYZI> out;
  out.resize(cloud.size());  // width = size, height = 1
  bool dense = true;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    pcl::PointXYZI& p = out[i];
    p.x = cloud.xyz[i].x();
    p.y = cloud.xyz[i].y();
    p.z = cloud.xyz[i].z();
    p.intensity = cloud.has_intensity() ? cloud.intensity[i] : 0.0f;
    dense = dense && finite(p);
  }
  out.is_dense = dense;
  return out;
}

geometry::PointCloud from_pcl(const pcl::PointCloud<pcl::PointXYZI>& cloud, FromPclInfo* info) {
  geometry::PointCloud out;
  out.reserve(cloud.size(), true, false, false);
  for (const pcl::PointXYZI& p : cloud) {
    if (!finite(p)) continue;
    out.xyz.emplace_back(p.x, p.y, p.z);
    out.intensity.push_back(p.intensity);
  }
  if (info) {
    info->points_in = cloud.size();
    info->dropped_non_finite = cloud.size() - out.size();
  }
  return out;
}

void write_pcl_map(const std::string& path, const geometry::PointCloud& cloud, MapFormat format) {
  const MapFormat resolved = resolve(path, format);
  const pcl::PointCloud<pcl::PointXYZI> pcl_cloud = to_pcl(cloud);
  int status = 0;
  // pcl::io reports some failures by return code and others by pcl::IOException (without the path).
  try {
    status = resolved == MapFormat::kPlyBinary ? pcl::io::savePLYFileBinary(path, pcl_cloud)
                                               : pcl::io::savePCDFileBinaryCompressed(path, pcl_cloud);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": cannot write the map: " + e.what());
  }
  if (status < 0)
    throw std::runtime_error(path + ": cannot write the map (pcl::io returned " + std::to_string(status) + ")");
}

}  // namespace colrio::pcl_interop
