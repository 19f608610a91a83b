#pragma once
// geometry::PointCloud <-> pcl::PointCloud<pcl::PointXYZI>, and map files written through pcl::io,
// for users who embed the core library beside PCL code. The one header of core that includes PCL:
// no other module includes it, so PCL stays out of everything that does not link colrio_pcl_interop.
#include <cstddef>
#include <string>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include "colrio/geometry/point_cloud.hpp"

namespace colrio::pcl_interop {

/// An unorganised PCL cloud (height 1) of the cloud's xyz and intensity. Intensity is 0 for every
/// point when the cloud has none; time and ring are not carried (PointXYZI has no such fields).
/// is_dense says whether every coordinate is finite. Throws std::invalid_argument if the cloud's
/// channels are inconsistent (an intensity channel of another size than xyz).
pcl::PointCloud<pcl::PointXYZI> to_pcl(const geometry::PointCloud& cloud);

struct FromPclInfo {
  std::size_t points_in = 0;           ///< points of the PCL cloud (width * height)
  std::size_t dropped_non_finite = 0;  ///< points skipped for a NaN/inf x, y or z
};

/// xyz and intensity of every point with finite coordinates, in the PCL cloud's order. Points with
/// a NaN/inf coordinate (organised clouds store missing returns so) are dropped, as read_pcd()
/// does, and counted in `info`. The result always has an intensity channel (PointXYZI has one);
/// time and ring stay empty.
geometry::PointCloud from_pcl(const pcl::PointCloud<pcl::PointXYZI>& cloud, FromPclInfo* info = nullptr);

enum class MapFormat {
  kByExtension,         ///< .pcd -> kPcdBinaryCompressed, .ply -> kPlyBinary (case-insensitive)
  kPcdBinaryCompressed, ///< pcl::io::savePCDFileBinaryCompressed
  kPlyBinary,           ///< pcl::io::savePLYFileBinary
};

/// Writes the cloud's xyz and intensity (see to_pcl) with pcl::io, e.g. for pcl_viewer or
/// CloudCompare. Throws std::invalid_argument naming the path if the format is kByExtension and
/// the extension is neither .pcd nor .ply, and std::runtime_error naming the path if writing fails
/// (a missing directory, no permission, a full disk).
void write_pcl_map(const std::string& path, const geometry::PointCloud& cloud,
                   MapFormat format = MapFormat::kByExtension);

}  // namespace colrio::pcl_interop
