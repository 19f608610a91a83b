#pragma once
// PCD (Point Cloud Data, v0.6/v0.7) files: read ascii, binary and binary_compressed; write binary.
//
// Channels: x y z always (float or double in the file); `intensity` if the file has such a field
// (any numeric type, converted to float); `time` and `ring` likewise when present under those
// names. Other fields are skipped.
//
// Non-finite points (NaN/inf in x, y or z, as organised clouds store missing returns) are dropped,
// never passed on: PointCloud holds valid points only. PcdReadInfo reports how many were dropped.
//
// Every problem (missing file, bad header, unsupported type, truncated or corrupt data) throws
// std::runtime_error whose message starts with the file path and says what is wrong.
#include <cstddef>
#include <string>

#include "colrio/geometry/point_cloud.hpp"

namespace colrio::io {

struct PcdReadInfo {
  std::size_t points_in_file = 0;       ///< POINTS (WIDTH * HEIGHT) of the header
  std::size_t dropped_non_finite = 0;   ///< points skipped for a NaN/inf coordinate
  std::string data_format;              ///< "ascii", "binary" or "binary_compressed"
};

geometry::PointCloud read_pcd(const std::string& path, PcdReadInfo* info = nullptr);

/// Writes binary PCD with fields x y z [intensity] [time] [ring] (the channels the cloud has).
/// Throws std::runtime_error if the file cannot be written or the cloud's channels are inconsistent.
void write_pcd(const std::string& path, const geometry::PointCloud& cloud);

}  // namespace colrio::io
