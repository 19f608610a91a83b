#include "colrio/codec/cloud_codec.hpp"

#include <zstd.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

#include "byte_io.hpp"
#include "colrio/codec/crc32.hpp"

namespace colrio::codec {
namespace {

using detail::BitReader;
using detail::BitWriter;
using detail::ByteReader;
using detail::ByteWriter;

constexpr std::uint8_t kMagic[4] = {'C', 'L', 'R', 'C'};
constexpr std::uint8_t kFlagIntensity = 1u << 0;
constexpr std::uint8_t kFlagTime = 1u << 1;
constexpr std::uint8_t kFlagRing = 1u << 2;
constexpr std::uint8_t kKnownFlags = kFlagIntensity | kFlagTime | kFlagRing;
// zstd level 3, the library default: on 0.2 m voxelised scans levels 9 and 19 save 0.3% and 1.9%
// of the bytes for 1.6x and 30x the encode time (docs/BENCHMARKS.md, Codec).
constexpr int kZstdLevel = 3;
constexpr std::int64_t kMaxTimeTicks = 8388608;  // kMaxAbsTimeS / kTimeStepS

struct Channels {
  bool intensity = false, time = false, ring = false;
  std::uint8_t flags() const {
    return static_cast<std::uint8_t>((intensity ? kFlagIntensity : 0) | (time ? kFlagTime : 0) |
                                     (ring ? kFlagRing : 0));
  }
};

// Bytes per point of each codec's decompressed payload. kQuantized, worst case: a key length
// byte and up to 62 key bits, 25-bit zigzag time deltas as 4-byte varints, 16-bit rings as 3;
// best case one byte per stream.
std::size_t fixed_bytes_per_point(const Channels& c) {
  return 12 + (c.intensity ? 4 : 0) + (c.time ? 4 : 0) + (c.ring ? 2 : 0);
}
std::size_t max_quantized_bytes_per_point(const Channels& c) {
  return 1 + 8 + (c.intensity ? 1 : 0) + (c.time ? 4 : 0) + (c.ring ? 3 : 0);
}
std::size_t min_quantized_bytes_per_point(const Channels& c) {
  return 1 + (c.intensity ? 1 : 0) + (c.time ? 1 : 0) + (c.ring ? 1 : 0);
}

std::string format_number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

[[noreturn]] void bad_point(std::size_t i, const char* channel, double value,
                            const std::string& why) {
  throw std::invalid_argument("encode_cloud: point " + std::to_string(i) + ": " + channel + " = " +
                              format_number(value) + " " + why);
}

struct NonFinite {
  std::size_t point;
  const char* channel;
  float value;
};

// The first NaN or inf among xyz and the float channels in `c`, if any.
std::optional<NonFinite> find_non_finite(const geometry::PointCloud& cloud, const Channels& c) {
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    for (int a = 0; a < 3; ++a)
      if (!std::isfinite(cloud.xyz[i][a]))
        return NonFinite{i, a == 0 ? "x" : a == 1 ? "y" : "z", cloud.xyz[i][a]};
    if (c.intensity && !std::isfinite(cloud.intensity[i]))
      return NonFinite{i, "intensity", cloud.intensity[i]};
    if (c.time && !std::isfinite(cloud.time[i])) return NonFinite{i, "time", cloud.time[i]};
  }
  return std::nullopt;
}

// ---- Morton order ----------------------------------------------------------------------------

// Spreads the low 21 bits of v so that bit k lands at bit 3k.
std::uint64_t spread_bits_3(std::uint64_t v) {
  v &= 0x1FFFFFu;
  v = (v | v << 32) & 0x1F00000000FFFFull;
  v = (v | v << 16) & 0x1F0000FF0000FFull;
  v = (v | v << 8) & 0x100F00F00F00F00Full;
  v = (v | v << 4) & 0x10C30C30C30C30C3ull;
  v = (v | v << 2) & 0x1249249249249249ull;
  return v;
}

std::uint64_t morton_key(const std::int32_t q[3]) {
  constexpr std::int64_t bias = -std::int64_t{kMinQuantizedCoordinate};  // to [0, 2^21)
  return spread_bits_3(static_cast<std::uint64_t>(q[0] + bias)) |
         spread_bits_3(static_cast<std::uint64_t>(q[1] + bias)) << 1 |
         spread_bits_3(static_cast<std::uint64_t>(q[2] + bias)) << 2;
}

// Inverse of spread_bits_3: gathers every third bit, from bit 0, into the low 21 bits.
std::uint64_t compact_bits_3(std::uint64_t v) {
  v &= 0x1249249249249249ull;
  v = (v ^ (v >> 2)) & 0x10C30C30C30C30C3ull;
  v = (v ^ (v >> 4)) & 0x100F00F00F00F00Full;
  v = (v ^ (v >> 8)) & 0x1F0000FF0000FFull;
  v = (v ^ (v >> 16)) & 0x1F00000000FFFFull;
  v = (v ^ (v >> 32)) & 0x1FFFFFu;
  return v;
}

constexpr std::uint64_t kMaxMortonKey = (std::uint64_t{1} << 63) - 1;

int bit_length(std::uint64_t v) {
  int n = 0;
  for (; v; v >>= 1) ++n;
  return n;
}

// Indices 0..n-1 ordered by key, ties in index order: LSD radix sort on 11-bit digits (stable),
// skipping digits every key shares (std::sort of (key, index) pairs was the largest cost of
// encoding a 70k-point scan).
std::vector<std::uint32_t> sort_by_key(const std::vector<std::uint64_t>& keys) {
  constexpr int kDigitBits = 11;
  constexpr std::size_t kBins = std::size_t{1} << kDigitBits;
  const std::size_t n = keys.size();
  std::vector<std::uint32_t> order(n), scratch(n);
  std::iota(order.begin(), order.end(), 0u);
  std::vector<std::size_t> count(kBins);
  for (int shift = 0; shift < 64; shift += kDigitBits) {
    std::fill(count.begin(), count.end(), 0);
    for (std::uint64_t k : keys) ++count[(k >> shift) & (kBins - 1)];
    if (n == 0 || count[(keys[0] >> shift) & (kBins - 1)] == n) continue;  // nothing to reorder
    std::size_t offset = 0;
    for (std::size_t& c : count) offset += std::exchange(c, offset);
    for (std::uint32_t i : order) scratch[count[(keys[i] >> shift) & (kBins - 1)]++] = i;
    order.swap(scratch);
  }
  return order;
}

// ---- zstd ------------------------------------------------------------------------------------

using Bytes = std::vector<std::uint8_t>;

// Each stream becomes its own zstd frame: the streams have very different statistics (bit
// lengths, near-random bits, intensities), and one frame would share one literal table across
// them (about 10% larger on the shared scans). Empty streams get no frame.
Bytes zstd_compress_streams(const std::vector<Bytes>& streams) {
  Bytes out;
  for (const Bytes& stream : streams) {
    if (stream.empty()) continue;
    const std::size_t base = out.size();
    out.resize(base + ZSTD_compressBound(stream.size()));
    const std::size_t n = ZSTD_compress(out.data() + base, out.size() - base, stream.data(),
                                        stream.size(), kZstdLevel);
    if (ZSTD_isError(n))
      throw std::runtime_error(std::string("encode_cloud: zstd: ") + ZSTD_getErrorName(n));
    out.resize(base + n);
  }
  return out;
}

// Decompresses the frames of [data, data + size) into exactly `raw_size` bytes. raw_size comes
// from a header already bounded by max_points, and every frame's declared content size is checked
// against it before anything is allocated, so a small payload cannot expand without bound.
Bytes zstd_decompress_frames(const std::uint8_t* data, std::size_t size, std::size_t raw_size) {
  struct Frame {
    std::size_t offset, compressed, content;
  };
  std::vector<Frame> frames;
  std::size_t total = 0;
  for (std::size_t pos = 0; pos < size;) {
    const std::size_t compressed = ZSTD_findFrameCompressedSize(data + pos, size - pos);
    if (ZSTD_isError(compressed))
      throw DecodeError("payload byte " + std::to_string(pos) + ": not a complete zstd frame (" +
                        ZSTD_getErrorName(compressed) + ")");
    const unsigned long long content = ZSTD_getFrameContentSize(data + pos, compressed);
    if (content == ZSTD_CONTENTSIZE_ERROR || content == ZSTD_CONTENTSIZE_UNKNOWN)
      throw DecodeError("payload byte " + std::to_string(pos) +
                        ": zstd frame does not declare its content size");
    if (content > raw_size - total)
      throw DecodeError("zstd frames hold more than the " + std::to_string(raw_size) +
                        " bytes the header declares");
    frames.push_back({pos, compressed, static_cast<std::size_t>(content)});
    total += static_cast<std::size_t>(content);
    pos += compressed;
  }
  if (total != raw_size)
    throw DecodeError("zstd frames hold " + std::to_string(total) + " bytes, the header declares " +
                      std::to_string(raw_size));
  Bytes raw(raw_size);
  const std::unique_ptr<ZSTD_DCtx, std::size_t (*)(ZSTD_DCtx*)> dctx(ZSTD_createDCtx(),
                                                                     ZSTD_freeDCtx);
  if (!dctx) throw std::bad_alloc();
  std::size_t out = 0;
  for (const Frame& f : frames) {
    const std::size_t n =
        ZSTD_decompressDCtx(dctx.get(), raw.data() + out, f.content, data + f.offset, f.compressed);
    if (ZSTD_isError(n)) throw DecodeError(std::string("zstd: ") + ZSTD_getErrorName(n));
    if (n != f.content)
      throw DecodeError("zstd frame produced " + std::to_string(n) + " bytes, it declares " +
                        std::to_string(f.content));
    out += n;
  }
  return raw;
}

// ---- payload encoders --------------------------------------------------------------------------

Bytes encode_raw(const geometry::PointCloud& cloud, const Channels& c) {
  Bytes out;
  out.reserve(cloud.size() * fixed_bytes_per_point(c));
  ByteWriter w{out};
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    for (int a = 0; a < 3; ++a) w.f32(cloud.xyz[i][a]);
    if (c.intensity) w.f32(cloud.intensity[i]);
    if (c.time) w.f32(cloud.time[i]);
    if (c.ring) w.u16(cloud.ring[i]);
  }
  return out;
}

// Byte planes, one stream each: for a channel of words, all lowest bytes, then all second bytes,
// ... The sign/exponent bytes of neighbouring floats repeat, which zstd then finds.
template <typename Word, typename Get>
void add_byte_planes(std::vector<Bytes>& streams, std::size_t n, Get get) {
  for (std::size_t b = 0; b < sizeof(Word); ++b) {
    Bytes plane(n);
    for (std::size_t i = 0; i < n; ++i) plane[i] = static_cast<std::uint8_t>(get(i) >> (8 * b));
    streams.push_back(std::move(plane));
  }
}

std::vector<Bytes> encode_lossless(const geometry::PointCloud& cloud, const Channels& c) {
  const std::size_t n = cloud.size();
  std::vector<Bytes> streams;
  for (int a = 0; a < 3; ++a)
    add_byte_planes<std::uint32_t>(
        streams, n, [&](std::size_t i) { return detail::float_bits(cloud.xyz[i][a]); });
  if (c.intensity)
    add_byte_planes<std::uint32_t>(
        streams, n, [&](std::size_t i) { return detail::float_bits(cloud.intensity[i]); });
  if (c.time)
    add_byte_planes<std::uint32_t>(
        streams, n, [&](std::size_t i) { return detail::float_bits(cloud.time[i]); });
  if (c.ring)
    add_byte_planes<std::uint16_t>(streams, n, [&](std::size_t i) { return cloud.ring[i]; });
  return streams;
}

std::vector<Bytes> encode_quantized(const geometry::PointCloud& cloud, const Channels& c,
                                    const EncodeOptions& options,
                                    std::vector<std::uint32_t>* decoded_order) {
  const std::size_t n = cloud.size();
  const double step = options.step_m;
  static const char* const kAxisName[3] = {"x", "y", "z"};
  // Sort by Morton key of the quantised position (ties by input index: deterministic blobs).
  std::vector<std::uint64_t> keys(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::int32_t q[3];
    for (int a = 0; a < 3; ++a) {
      const double scaled = std::nearbyint(static_cast<double>(cloud.xyz[i][a]) / step);
      if (!(scaled >= kMinQuantizedCoordinate && scaled <= kMaxQuantizedCoordinate))
        bad_point(i, kAxisName[a], cloud.xyz[i][a],
                  "m is outside [" + format_number(kMinQuantizedCoordinate * step) + ", " +
                      format_number(kMaxQuantizedCoordinate * step) +
                      "] m, the range representable at step " + format_number(step) + " m");
      q[a] = static_cast<std::int32_t>(scaled);
    }
    keys[i] = morton_key(q);
  }
  std::vector<std::int64_t> time_ticks;
  if (c.time) {
    time_ticks.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const double ticks = std::nearbyint(cloud.time[i] / kTimeStepS);
      if (!(std::abs(ticks) < kMaxTimeTicks))
        bad_point(i, "time", cloud.time[i],
                  "s is outside +-" + format_number(kMaxTimeTicks * kTimeStepS) +
                      " s, the range representable at 1 us");
      time_ticks[i] = static_cast<std::int64_t>(ticks);
    }
  }
  const std::vector<std::uint32_t> order = sort_by_key(keys);
  if (decoded_order) *decoded_order = order;

  // Key deltas d >= 0 as bit length L (one byte) plus the L - 1 bits below the leading one.
  Bytes key_lengths(n), key_bits;
  key_bits.reserve(3 * n);
  BitWriter bits{key_bits};
  std::uint64_t previous_key = 0;
  for (std::size_t j = 0; j < n; ++j) {
    const std::uint64_t delta = keys[order[j]] - previous_key;
    previous_key = keys[order[j]];
    const int length = bit_length(delta);
    key_lengths[j] = static_cast<std::uint8_t>(length);
    if (length > 1) bits.bits(delta, length - 1);
  }
  bits.flush();
  std::vector<Bytes> streams;
  streams.push_back(std::move(key_lengths));
  streams.push_back(std::move(key_bits));

  if (c.intensity) {
    // Codes delta-coded modulo 256: neighbouring surfaces have similar reflectivity.
    const double codes_per_unit = 255.0 / options.intensity_max;
    Bytes codes(n);
    std::uint8_t previous = 0;
    for (std::size_t j = 0; j < n; ++j) {
      const double code = std::nearbyint(cloud.intensity[order[j]] * codes_per_unit);
      const auto current = static_cast<std::uint8_t>(std::clamp(code, 0.0, 255.0));
      codes[j] = static_cast<std::uint8_t>(current - previous);
      previous = current;
    }
    streams.push_back(std::move(codes));
  }
  if (c.time) {
    Bytes stream;
    ByteWriter w{stream};
    std::int64_t previous = 0;
    for (std::uint32_t i : order) {
      w.varint(detail::zigzag(time_ticks[i] - previous));
      previous = time_ticks[i];
    }
    streams.push_back(std::move(stream));
  }
  if (c.ring) {
    Bytes stream;
    ByteWriter w{stream};
    for (std::uint32_t i : order) w.varint(cloud.ring[i]);
    streams.push_back(std::move(stream));
  }
  return streams;
}

// ---- payload decoders --------------------------------------------------------------------------

void resize_channels(geometry::PointCloud& cloud, std::size_t n, const Channels& c) {
  cloud.xyz.resize(n);
  if (c.intensity) cloud.intensity.resize(n);
  if (c.time) cloud.time.resize(n);
  if (c.ring) cloud.ring.resize(n);
}

void decode_raw(ByteReader& r, std::size_t n, const Channels& c, geometry::PointCloud& cloud) {
  for (std::size_t i = 0; i < n; ++i) {
    for (int a = 0; a < 3; ++a) cloud.xyz[i][a] = r.f32("raw xyz");
    if (c.intensity) cloud.intensity[i] = r.f32("raw intensity");
    if (c.time) cloud.time[i] = r.f32("raw time");
    if (c.ring) cloud.ring[i] = r.u16("raw ring");
  }
}

template <typename Word, typename Set>
void read_byte_planes(ByteReader& r, std::size_t n, const char* what, Set set) {
  r.need(n * sizeof(Word), what);
  const std::uint8_t* planes = r.data + r.pos;
  for (std::size_t i = 0; i < n; ++i) {
    Word w = 0;
    for (std::size_t b = 0; b < sizeof(Word); ++b)
      w = static_cast<Word>(w | static_cast<Word>(planes[b * n + i]) << (8 * b));
    set(i, w);
  }
  r.pos += n * sizeof(Word);
}

void decode_lossless(ByteReader& r, std::size_t n, const Channels& c, geometry::PointCloud& cloud) {
  for (int a = 0; a < 3; ++a)
    read_byte_planes<std::uint32_t>(r, n, "lossless xyz", [&](std::size_t i, std::uint32_t w) {
      cloud.xyz[i][a] = detail::bits_float(w);
    });
  if (c.intensity)
    read_byte_planes<std::uint32_t>(
        r, n, "lossless intensity",
        [&](std::size_t i, std::uint32_t w) { cloud.intensity[i] = detail::bits_float(w); });
  if (c.time)
    read_byte_planes<std::uint32_t>(r, n, "lossless time", [&](std::size_t i, std::uint32_t w) {
      cloud.time[i] = detail::bits_float(w);
    });
  if (c.ring)
    read_byte_planes<std::uint16_t>(r, n, "lossless ring",
                                    [&](std::size_t i, std::uint16_t w) { cloud.ring[i] = w; });
}

void decode_quantized(ByteReader& r, std::size_t n, const Channels& c, float step,
                      float intensity_max, geometry::PointCloud& cloud) {
  r.need(n, "key length stream");
  const std::uint8_t* lengths = r.data + r.pos;
  r.pos += n;
  std::size_t total_bits = 0;
  for (std::size_t j = 0; j < n; ++j) {
    if (lengths[j] > 63)
      throw DecodeError("key length stream: point " + std::to_string(j) + " has a " +
                        std::to_string(lengths[j]) + "-bit key delta (at most 63)");
    if (lengths[j] > 1) total_bits += lengths[j] - 1u;
  }
  const std::size_t bit_bytes = (total_bits + 7) / 8;
  r.need(bit_bytes, "key bit stream");
  BitReader bits{r.data + r.pos, bit_bytes};
  r.pos += bit_bytes;
  constexpr std::int64_t bias = -std::int64_t{kMinQuantizedCoordinate};
  std::uint64_t key = 0;
  for (std::size_t j = 0; j < n; ++j) {
    const int length = lengths[j];
    const std::uint64_t delta =
        length == 0 ? 0
                    : (std::uint64_t{1} << (length - 1)) | bits.bits(length - 1, "key bit stream");
    if (delta > kMaxMortonKey - key)
      throw DecodeError("key bit stream: point " + std::to_string(j) +
                        " leaves the 63-bit key range");
    key += delta;
    for (int a = 0; a < 3; ++a) {
      const auto q = static_cast<std::int64_t>(compact_bits_3(key >> a)) - bias;
      cloud.xyz[j][a] = static_cast<float>(static_cast<double>(q) * step);
    }
  }
  if (!bits.at_end_with_zero_padding())
    throw DecodeError("key bit stream: unused bits at its end are not zero");

  if (c.intensity) {
    r.need(n, "intensity stream");
    const double units_per_code = intensity_max / 255.0;
    std::uint8_t code = 0;
    for (std::size_t j = 0; j < n; ++j) {
      code = static_cast<std::uint8_t>(code + r.data[r.pos + j]);
      cloud.intensity[j] = static_cast<float>(code * units_per_code);
    }
    r.pos += n;
  }
  if (c.time) {
    std::int64_t ticks = 0;
    for (std::size_t j = 0; j < n; ++j) {
      ticks += detail::unzigzag(r.varint("time stream"));
      if (ticks <= -kMaxTimeTicks || ticks >= kMaxTimeTicks)
        throw DecodeError("time stream: point " + std::to_string(j) + " leaves the time range");
      cloud.time[j] = static_cast<float>(static_cast<double>(ticks) * kTimeStepS);
    }
  }
  if (c.ring) {
    for (std::size_t j = 0; j < n; ++j) {
      const std::uint32_t ring = r.varint("ring stream");
      if (ring > std::numeric_limits<std::uint16_t>::max())
        throw DecodeError("ring stream: point " + std::to_string(j) + " has ring " +
                          std::to_string(ring) + " > 65535");
      cloud.ring[j] = static_cast<std::uint16_t>(ring);
    }
  }
}

// ---- header ------------------------------------------------------------------------------------

struct Header {
  Codec codec;
  Channels channels;
  float step_m = 0, intensity_max = 0;
  std::uint32_t point_count = 0, raw_size = 0, payload_size = 0, payload_crc = 0;
};

void write_header(std::vector<std::uint8_t>& out, const Header& h) {
  ByteWriter w{out};
  for (std::uint8_t m : kMagic) w.u8(m);
  w.u8(kBlobVersion);
  w.u8(static_cast<std::uint8_t>(h.codec));
  w.u8(h.channels.flags());
  w.u8(0);
  w.f32(h.step_m);
  w.f32(h.intensity_max);
  w.u32(h.point_count);
  w.u32(h.raw_size);
  w.u32(h.payload_size);
  w.u32(h.payload_crc);
  w.u32(crc32(out.data(), out.size()));
}

Header read_header(const std::uint8_t* data, std::size_t size, std::size_t max_points) {
  if (data == nullptr && size != 0) throw DecodeError("blob pointer is null");
  if (size < kBlobHeaderSize)
    throw DecodeError("blob truncated: " + std::to_string(size) + " bytes, shorter than the " +
                      std::to_string(kBlobHeaderSize) + "-byte header");
  if (!std::equal(std::begin(kMagic), std::end(kMagic), data))
    throw DecodeError("wrong magic: not a CoLRIO cloud blob");
  ByteReader r{data, kBlobHeaderSize, 4};
  const std::uint8_t version = r.u8("header");
  if (version != kBlobVersion)
    throw DecodeError("unsupported blob version " + std::to_string(version) +
                      " (this decoder reads version " + std::to_string(kBlobVersion) + ")");
  const std::uint8_t codec = r.u8("header");
  const std::uint8_t flags = r.u8("header");
  const std::uint8_t reserved = r.u8("header");
  Header h;
  h.step_m = r.f32("header");
  h.intensity_max = r.f32("header");
  h.point_count = r.u32("header");
  h.raw_size = r.u32("header");
  h.payload_size = r.u32("header");
  h.payload_crc = r.u32("header");
  const std::uint32_t header_crc = r.u32("header");
  if (header_crc != crc32(data, kBlobHeaderSize - 4))
    throw DecodeError("header checksum mismatch: the header is corrupt");

  if (codec > static_cast<std::uint8_t>(Codec::kQuantized))
    throw DecodeError("unknown codec id " + std::to_string(codec));
  h.codec = static_cast<Codec>(codec);
  if (flags & ~kKnownFlags) throw DecodeError("unknown channel flags 0x" + std::to_string(flags));
  if (reserved != 0) throw DecodeError("reserved header byte is not 0");
  h.channels = {(flags & kFlagIntensity) != 0, (flags & kFlagTime) != 0, (flags & kFlagRing) != 0};
  const bool quantized = h.codec == Codec::kQuantized;
  if (quantized ? !(h.step_m >= kMinStepM && h.step_m <= kMaxStepM) : h.step_m != 0)
    throw DecodeError("invalid step " + format_number(h.step_m) + " for this codec");
  const bool scaled_intensity = quantized && h.channels.intensity;
  if (scaled_intensity ? !(std::isfinite(h.intensity_max) && h.intensity_max > 0)
                       : h.intensity_max != 0)
    throw DecodeError("invalid intensity_max " + format_number(h.intensity_max) +
                      " for this codec");
  if (h.point_count > max_points)
    throw DecodeError("blob declares " + std::to_string(h.point_count) +
                      " points, more than the limit " + std::to_string(max_points));

  const std::size_t n = h.point_count;
  if (quantized) {
    const std::size_t lo = n * min_quantized_bytes_per_point(h.channels);
    const std::size_t hi = n * max_quantized_bytes_per_point(h.channels);
    if (h.raw_size < lo || h.raw_size > hi)
      throw DecodeError("declared payload size " + std::to_string(h.raw_size) +
                        " is impossible for " + std::to_string(n) + " points (" +
                        std::to_string(lo) + " to " + std::to_string(hi) + " bytes)");
  } else if (h.raw_size != n * fixed_bytes_per_point(h.channels)) {
    throw DecodeError("declared payload size " + std::to_string(h.raw_size) + " does not match " +
                      std::to_string(n) + " points of " +
                      std::to_string(fixed_bytes_per_point(h.channels)) + " bytes");
  }
  if (h.codec == Codec::kRawFloat32 && h.payload_size != h.raw_size)
    throw DecodeError("raw payload stored size " + std::to_string(h.payload_size) +
                      " differs from its declared size " + std::to_string(h.raw_size));
  const std::size_t expected = kBlobHeaderSize + static_cast<std::size_t>(h.payload_size);
  if (size < expected)
    throw DecodeError("blob truncated: " + std::to_string(size) + " bytes, the header declares " +
                      std::to_string(expected));
  if (size > expected)
    throw DecodeError("blob has " + std::to_string(size - expected) +
                      " trailing bytes after the declared payload");
  return h;
}

Channels requested_channels(const geometry::PointCloud& cloud, const EncodeOptions& options) {
  return {cloud.has_intensity(), options.keep_time && cloud.has_time(),
          options.keep_ring && cloud.has_ring()};
}

void check_cloud(const geometry::PointCloud& cloud, const Channels& c) {
  if (!cloud.consistent())
    throw std::invalid_argument(
        "encode_cloud: inconsistent channels: " + std::to_string(cloud.xyz.size()) + " points, " +
        std::to_string(cloud.intensity.size()) + " intensities, " +
        std::to_string(cloud.time.size()) + " times, " + std::to_string(cloud.ring.size()) +
        " rings");
  if (cloud.size() > std::numeric_limits<std::uint32_t>::max() / 32)
    throw std::invalid_argument("encode_cloud: " + std::to_string(cloud.size()) +
                                " points do not fit a blob");
  if (const auto bad = find_non_finite(cloud, c))
    bad_point(bad->point, bad->channel, bad->value, "is not finite");
}

}  // namespace

std::vector<std::uint8_t> encode_cloud(const geometry::PointCloud& cloud,
                                       const EncodeOptions& options) {
  return encode_cloud(cloud, options, nullptr);
}

std::vector<std::uint8_t> encode_cloud(const geometry::PointCloud& cloud,
                                       const EncodeOptions& options,
                                       std::vector<std::uint32_t>* decoded_order) {
  const Channels c = requested_channels(cloud, options);
  check_cloud(cloud, c);
  if (decoded_order) {
    decoded_order->resize(cloud.size());
    std::iota(decoded_order->begin(), decoded_order->end(), 0u);
  }
  Header h;
  h.codec = options.codec;
  h.channels = c;
  h.point_count = static_cast<std::uint32_t>(cloud.size());
  std::vector<Bytes> streams;
  Bytes payload;
  switch (options.codec) {
    case Codec::kRawFloat32:
      payload = encode_raw(cloud, c);
      h.raw_size = static_cast<std::uint32_t>(payload.size());
      break;
    case Codec::kLossless:
      streams = encode_lossless(cloud, c);
      break;
    case Codec::kQuantized:
      if (!(options.step_m >= kMinStepM && options.step_m <= kMaxStepM))
        throw std::invalid_argument("encode_cloud: step_m = " + format_number(options.step_m) +
                                    " m is outside [" + format_number(kMinStepM) + ", " +
                                    format_number(kMaxStepM) + "] m");
      if (c.intensity && !(std::isfinite(options.intensity_max) && options.intensity_max > 0))
        throw std::invalid_argument(
            "encode_cloud: intensity_max = " + format_number(options.intensity_max) +
            " must be finite and positive");
      h.step_m = options.step_m;
      h.intensity_max = c.intensity ? options.intensity_max : 0.f;
      streams = encode_quantized(cloud, c, options, decoded_order);
      break;
    default:
      throw std::invalid_argument("encode_cloud: unknown codec id " +
                                  std::to_string(static_cast<int>(options.codec)));
  }
  if (options.codec != Codec::kRawFloat32) {
    std::size_t raw_size = 0;
    for (const Bytes& stream : streams) raw_size += stream.size();
    h.raw_size = static_cast<std::uint32_t>(raw_size);
    payload = zstd_compress_streams(streams);
  }
  h.payload_size = static_cast<std::uint32_t>(payload.size());
  h.payload_crc = crc32(payload.data(), payload.size());

  std::vector<std::uint8_t> blob;
  blob.reserve(kBlobHeaderSize + payload.size());
  write_header(blob, h);
  blob.insert(blob.end(), payload.begin(), payload.end());
  return blob;
}

BlobInfo inspect_blob(const std::uint8_t* data, std::size_t size, std::size_t max_points) {
  const Header h = read_header(data, size, max_points);
  return {h.codec,         h.step_m,        h.point_count, h.channels.intensity,
          h.channels.time, h.channels.ring, size,          h.intensity_max};
}

geometry::PointCloud decode_cloud(const std::uint8_t* data, std::size_t size,
                                  std::size_t max_points) {
  const Header h = read_header(data, size, max_points);
  const std::uint8_t* payload = data + kBlobHeaderSize;
  if (crc32(payload, h.payload_size) != h.payload_crc)
    throw DecodeError("payload checksum mismatch: the payload is corrupt");

  std::vector<std::uint8_t> raw;
  ByteReader r{payload, h.payload_size};
  if (h.codec != Codec::kRawFloat32) {
    raw = zstd_decompress_frames(payload, h.payload_size, h.raw_size);
    r = ByteReader{raw.data(), raw.size()};
  }
  geometry::PointCloud cloud;
  resize_channels(cloud, h.point_count, h.channels);
  switch (h.codec) {
    case Codec::kRawFloat32:
      decode_raw(r, h.point_count, h.channels, cloud);
      break;
    case Codec::kLossless:
      decode_lossless(r, h.point_count, h.channels, cloud);
      break;
    case Codec::kQuantized:
      decode_quantized(r, h.point_count, h.channels, h.step_m, h.intensity_max, cloud);
      break;
  }
  if (r.remaining() != 0)
    throw DecodeError("payload has " + std::to_string(r.remaining()) +
                      " unused bytes after the last stream");
  // The float codecs carry any bit pattern. Our encoder never writes NaN or inf, so a blob that
  // holds one is corrupt, and receivers can rely on finite clouds.
  if (h.codec != Codec::kQuantized)
    if (const auto bad = find_non_finite(cloud, h.channels))
      throw DecodeError("point " + std::to_string(bad->point) + ": " + bad->channel +
                        " is not finite");
  return cloud;
}

}  // namespace colrio::codec
