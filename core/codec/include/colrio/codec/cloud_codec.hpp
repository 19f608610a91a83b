#pragma once
// Keyframe point clouds as self-describing byte blobs, for the Keyframe message.
//
// Three codecs:
// - kQuantized (default): every body-frame coordinate is rounded to a multiple of step_m, so the
//   error per coordinate is at most step_m / 2 (plus half a float ulp of the coordinate when the
//   decoder turns the integer back into a float: under 4 um up to 100 m). Points are sorted by the
//   Morton (Z-order) key of their quantised position, so neighbours in the blob are neighbours in
//   space; the key deltas (>= 0) are coded as a bit length plus the bits below the leading one,
//   and every stream is compressed with zstd. The decoded cloud is in that sorted order, not the
//   input order (every channel of a point stays with its point). Intensity is 8 bits: code =
//   round(I * 255 / intensity_max) clamped to [0, 255], decoded as code * intensity_max / 255; with
//   the default intensity_max = 255 an integer sensor intensity in 0..255 (VLP-16) is exact. Time
//   is quantised to 1 us (error <= 0.5 us); ring is exact.
// - kLossless: the floats' bit patterns as byte planes (per channel: all first bytes, then all
//   second bytes, ...), each plane compressed with zstd. Decoding gives the input bit for bit, in
//   input order.
// - kRawFloat32: uncompressed little-endian records x y z [intensity] [time] (float32) [ring]
//   (uint16), in input order: 16 bytes per point for x y z intensity, the baseline to compare with.
//
// Blob layout, version 1, all integers little-endian (kBlobHeaderSize = 36 bytes of header):
//   0  char[4]  magic "CLRC"
//   4  uint8    version (1)
//   5  uint8    codec (Codec)
//   6  uint8    flags: bit 0 intensity, bit 1 time, bit 2 ring; other bits 0
//   7  uint8    reserved, 0
//   8  float32  step_m (kQuantized: finite, > 0; otherwise 0)
//   12 float32  intensity_max (kQuantized with intensity: finite, > 0; otherwise 0)
//   16 uint32   point count
//   20 uint32   payload size once decompressed, all streams (kRawFloat32: the stored size)
//   24 uint32   stored payload size (the bytes after the header; the blob is exactly header + this)
//   28 uint32   CRC-32 of the stored payload
//   32 uint32   CRC-32 of header bytes 0..31
// The stored payload of kLossless and kQuantized is a sequence of zstd frames, one per non-empty
// stream, each declaring its content size; their contents concatenated are the streams in order.
// kQuantized streams, for n points in Morton order (key = bits of x, y, z interleaved, x lowest,
// each coordinate q + 2^20 on 21 bits):
//   key lengths  n bytes: bit length L (0..63) of delta_j = key_j - key_(j-1), key_(-1) = 0
//   key bits     the L - 1 bits of each delta below its leading one, MSB first, zero-padded
//   intensity    n bytes: code_j - code_(j-1) modulo 256                  (if flag bit 0)
//   time         n zigzag LEB128 varints: microseconds, delta to the previous point (if bit 1)
//   ring         n LEB128 varints                                         (if flag bit 2)
// kLossless streams: byte planes of x, y, z, then intensity, time (4 planes each), ring (2).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "colrio/codec/decode_error.hpp"
#include "colrio/geometry/point_cloud.hpp"

namespace colrio::codec {

enum class Codec : std::uint8_t { kRawFloat32 = 0, kLossless = 1, kQuantized = 2 };

inline constexpr std::size_t kBlobHeaderSize = 36;
inline constexpr std::uint8_t kBlobVersion = 1;

/// Quantised coordinates are signed 21-bit integers, [-2^20, 2^20 - 1] (the Morton key holds
/// 3 x 21 bits): at the default 1 cm step a coordinate may lie within about +-10.5 km of the body
/// origin. Encoder and decoder accept exactly this range.
inline constexpr std::int32_t kMinQuantizedCoordinate = -(1 << 20);
inline constexpr std::int32_t kMaxQuantizedCoordinate = (1 << 20) - 1;
/// Accepted steps: a micrometre to a kilometre (the whole 21-bit range stays a finite float).
inline constexpr float kMinStepM = 1e-6f, kMaxStepM = 1e3f;
inline constexpr double kTimeStepS = 1e-6;  ///< kQuantized time resolution
/// kQuantized times lie within +-2^23 us (8.39 s): beyond that a float32 cannot hold 1 us.
inline constexpr double kMaxAbsTimeS = 8388608 * kTimeStepS;

struct EncodeOptions {
  Codec codec = Codec::kQuantized;
  float step_m = 0.01f;         ///< kQuantized only: quantisation step, metres (kMinStepM..kMaxStepM)
  bool keep_time = false;       ///< store the time channel (when the cloud has one)
  bool keep_ring = false;       ///< store the ring channel (when the cloud has one)
  float intensity_max = 255.f;  ///< kQuantized only: sensor intensity mapped to code 255
};

/// Encodes `cloud` (intensity is kept whenever the cloud has it). Throws std::invalid_argument,
/// naming the point and channel, on NaN/inf values, inconsistent channel sizes, coordinates
/// outside the range representable at step_m, or invalid options.
std::vector<std::uint8_t> encode_cloud(const geometry::PointCloud& cloud,
                                       const EncodeOptions& options);

/// As above, and sets (*decoded_order)[j] to the input index of the decoded cloud's point j (the
/// identity except for kQuantized), so a sender can keep per-point data aligned with the receiver.
std::vector<std::uint8_t> encode_cloud(const geometry::PointCloud& cloud,
                                       const EncodeOptions& options,
                                       std::vector<std::uint32_t>* decoded_order);

struct BlobInfo {
  Codec codec;
  float step_m;  ///< 0 unless kQuantized
  std::uint32_t point_count;
  bool has_intensity, has_time, has_ring;
  std::size_t size_bytes;   ///< the whole blob, header included
  float intensity_max = 0;  ///< kQuantized with intensity: the value of code 255; otherwise 0
};

/// Validates the header only (magic, version, header checksum, codec id, flags, step, declared
/// sizes against `size` and the point count against max_points); throws DecodeError otherwise.
BlobInfo inspect_blob(const std::uint8_t* data, std::size_t size,
                      std::size_t max_points = 1u << 22);

/// Full decode: inspect_blob, payload checksum, bounded decompression (the output buffer is sized
/// from the validated header before anything is allocated), then the payload itself. Never reads
/// out of bounds; throws DecodeError saying what is wrong. A decoded cloud is consistent and
/// finite (float codecs: a NaN or inf in the payload is rejected as corrupt).
geometry::PointCloud decode_cloud(const std::uint8_t* data, std::size_t size,
                                  std::size_t max_points = 1u << 22);

inline geometry::PointCloud decode_cloud(const std::vector<std::uint8_t>& blob,
                                         std::size_t max_points = 1u << 22) {
  return decode_cloud(blob.data(), blob.size(), max_points);
}

}  // namespace colrio::codec
