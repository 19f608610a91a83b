#pragma once
// Range crop: keep the points whose distance from the sensor origin is in [min_range, max_range].
// Drops the vehicle itself (near returns) and sparse far returns; keeps every channel.
#include "colrio/geometry/point_cloud.hpp"

namespace colrio::lidar {

/// Throws std::invalid_argument if min_range < 0, max_range < min_range or the cloud's channels
/// have different lengths. Non-finite points are dropped.
geometry::PointCloud crop_range(const geometry::PointCloud& in, double min_range, double max_range);

}  // namespace colrio::lidar
