#pragma once
// Scan Context++ polar context (PC) of a keyframe cloud (Kim, Choi and Kim, "Scan Context++:
// Structural Place Recognition Robust to Rotation and Lateral Variations in Urban Environments",
// T-RO 2021), with its two sub-descriptors: the ring key (retrieval) and the sector key (coarse
// yaw).
//
// Element order, the same everywhere (here, in the Keyframe message, in the database):
// row-major, rings x sectors. values[ring * sectors + sector] is
//   ring   = range bin, inner to outer: ring i holds points with i * max_radius / rings <= r < (i+1) * ...
//   sector = azimuth bin, from +x counter-clockwise (towards +y): sector j holds points with
//            j * 2 pi / sectors <= atan2(y, x) mod 2 pi < (j+1) * 2 pi / sectors.
// A bin holds the highest point in it, as height above the sensor origin plus `height_offset`
// (clamped at 0), so values are non-negative and 0 means "no point". Points are in the body frame
// (z up, the keyframe cloud as the robot sends it); the polar origin is the body origin, or the
// body origin shifted sideways for the lateral augmentation.
//
// Choice of the paper's representations: we build PC (polar) only. PC gives the yaw between two
// visits, which the loop verification needs as its initial guess, and with root-shifted copies of
// the candidate (lateral augmentation, `augment_laterally`) it covers the lane offsets that CC
// (cartesian context) was designed for; CC recovers only a lateral offset and a 0/180 degree
// heading, so it would add a second database without adding a yaw.
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "colrio/geometry/point_cloud.hpp"

namespace colrio::place {

struct ScanContextParams {
  int rings = 20;             ///< range bins, 1..65535 (the message stores uint16)
  int sectors = 60;           ///< azimuth bins, 1..65535 (6 degrees each by default)
  float max_radius = 80.0f;   ///< metres; points at or beyond are ignored
  /// Metres added to every point's z: the sensor sits about this high above the lowest structure
  /// that matters (a ground vehicle sees the ground at about -0.5 to -2 m in its body frame).
  /// Points lower than -height_offset count as height 0.
  float height_offset = 2.0f;

  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

class ScanContext {
 public:
  /// Empty 0x0 descriptor (compare() treats it as matching nothing).
  ScanContext() = default;

  /// The polar context of `cloud` around the polar origin `origin` (x, y in the cloud's frame,
  /// metres). Throws std::invalid_argument on bad params or a non-finite point (naming its index).
  static ScanContext from_cloud(const geometry::PointCloud& cloud, const ScanContextParams& params,
                                const Eigen::Vector2f& origin = Eigen::Vector2f::Zero());

  /// Adopts a row-major rings x sectors matrix (element order above). Throws
  /// std::invalid_argument on a zero or oversized shape, a size that is not rings * sectors, or an
  /// element that is negative or not finite (naming its ring and sector).
  static ScanContext from_row_major(int rings, int sectors, std::vector<float> values);

  int rings() const { return rings_; }
  int sectors() const { return sectors_; }
  bool empty() const { return values_.empty(); }
  float at(int ring, int sector) const { return values_[static_cast<std::size_t>(ring) * sectors_ + sector]; }
  /// rings * sectors values, row-major (see the header comment).
  const std::vector<float>& values() const { return values_; }
  /// Mean of each ring over its sectors: invariant to rotation about z (a rotation only permutes
  /// the sectors), so it indexes the database.
  const std::vector<float>& ring_key() const { return ring_key_; }
  /// Mean of each sector over its rings: a rotation shifts it circularly, which gives a coarse yaw.
  const std::vector<float>& sector_key() const { return sector_key_; }
  /// Euclidean norm of each sector's column, for the column cosine distance.
  const std::vector<float>& column_norms() const { return column_norms_; }

 private:
  void compute_keys();

  int rings_ = 0, sectors_ = 0;
  std::vector<float> values_, ring_key_, sector_key_, column_norms_;
};

/// One root-shifted copy of a keyframe's descriptor: the polar context seen from the point
/// (0, lateral_offset) of the body frame (y = left). A query taken `lateral_offset` metres to the
/// left of the keyframe (a neighbouring lane, or the other side of the street when driving back)
/// matches this copy better than the keyframe's own descriptor.
struct LateralAugmentation {
  float lateral_offset = 0.0f;  ///< metres along body +y
  ScanContext descriptor;
};

/// The paper's root-shifted augmentation: one descriptor per non-zero entry of `lateral_offsets`.
/// Throws like ScanContext::from_cloud, and std::invalid_argument on a non-finite offset.
std::vector<LateralAugmentation> augment_laterally(const geometry::PointCloud& cloud,
                                                   const ScanContextParams& params,
                                                   const std::vector<float>& lateral_offsets);

/// Default offsets for augment_laterally: about one lane to either side.
inline const std::vector<float>& default_lateral_offsets() {
  static const std::vector<float> offsets{-2.0f, 2.0f};
  return offsets;
}

}  // namespace colrio::place
