#pragma once
// The one point-cloud container passed between modules (sensor frames, keyframe clouds, maps).
// Structure of arrays: every algorithm touches only the channels it needs, and optional channels
// stay empty when a source does not provide them.
#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace colrio::geometry {

struct PointCloud {
  std::vector<Eigen::Vector3f> xyz;  ///< metres, in the frame the owner documents
  std::vector<float> intensity;      ///< sensor units (VLP-16: 0..255); empty if absent
  std::vector<float> time;           ///< seconds since the sweep's first firing; empty if absent
  std::vector<std::uint16_t> ring;   ///< laser index, 0 = lowest beam; empty if absent

  std::size_t size() const { return xyz.size(); }
  bool empty() const { return xyz.empty(); }
  bool has_intensity() const { return !intensity.empty(); }
  bool has_time() const { return !time.empty(); }
  bool has_ring() const { return !ring.empty(); }

  void clear() {
    xyz.clear();
    intensity.clear();
    time.clear();
    ring.clear();
  }
  void reserve(std::size_t n, bool with_intensity = true, bool with_time = true,
               bool with_ring = true) {
    xyz.reserve(n);
    if (with_intensity) intensity.reserve(n);
    if (with_time) time.reserve(n);
    if (with_ring) ring.reserve(n);
  }

  /// True when every present channel has one entry per point.
  bool consistent() const {
    const std::size_t n = xyz.size();
    return (intensity.empty() || intensity.size() == n) && (time.empty() || time.size() == n) &&
           (ring.empty() || ring.size() == n);
  }
};

}  // namespace colrio::geometry
