// libFuzzer target for the keyframe cloud decoder (build and run: README.md in this directory).
//
// Any input must either decode or throw DecodeError: no other exception, no crash, no sanitizer
// report. A blob that decodes must also survive a round trip: encoding the decoded cloud with the
// blob's own settings and decoding again gives the same cloud bit for bit (for kQuantized the
// decoded points are on the grid and in Morton order already, so re-quantising changes nothing).
//
// Random mutations almost never keep the two CRC-32s valid, which would confine the fuzzer to the
// header checks; so every input is also tried "resealed", with both checksums recomputed, which
// lets mutations reach the zstd frames and the stream decoders behind them.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "colrio/codec/cloud_codec.hpp"
#include "colrio/codec/crc32.hpp"

namespace {

using colrio::codec::BlobInfo;
using colrio::codec::DecodeError;
using colrio::geometry::PointCloud;

// Small enough that a lying header cannot make one run slow, large enough for real keyframes.
constexpr std::size_t kMaxPoints = std::size_t{1} << 16;

[[noreturn]] void fail(const char* what) {
  std::fprintf(stderr, "codec_fuzz: %s\n", what);
  std::abort();
}

template <typename T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

void check_blob(const std::uint8_t* data, std::size_t size) {
  BlobInfo info{};
  try {
    info = colrio::codec::inspect_blob(data, size, kMaxPoints);
  } catch (const DecodeError&) {
    try {
      colrio::codec::decode_cloud(data, size, kMaxPoints);
    } catch (const DecodeError&) {
      return;
    }
    fail("decode_cloud accepted a blob inspect_blob rejected");
  }
  PointCloud cloud;
  try {
    cloud = colrio::codec::decode_cloud(data, size, kMaxPoints);
  } catch (const DecodeError&) {
    return;
  }
  if (cloud.size() != info.point_count || !cloud.consistent())
    fail("decoded cloud disagrees with its header");

  colrio::codec::EncodeOptions options;
  options.codec = info.codec;
  options.step_m = info.step_m;
  options.intensity_max = info.has_intensity && info.codec == colrio::codec::Codec::kQuantized
                              ? info.intensity_max
                              : 255.f;
  options.keep_time = info.has_time;
  options.keep_ring = info.has_ring;
  PointCloud again;
  try {
    again = colrio::codec::decode_cloud(colrio::codec::encode_cloud(cloud, options));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "codec_fuzz: re-encoding a decoded cloud failed: %s\n", e.what());
    std::abort();
  }
  if (!same_bits(cloud.xyz, again.xyz) || !same_bits(cloud.intensity, again.intensity) ||
      !same_bits(cloud.time, again.time) || !same_bits(cloud.ring, again.ring))
    fail("decode(encode(decoded cloud)) differs from the decoded cloud");
}

void put_u32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  check_blob(data, size);
  if (size < colrio::codec::kBlobHeaderSize) return 0;
  std::vector<std::uint8_t> sealed(data, data + size);
  const std::size_t payload_size =
      sealed[24] | sealed[25] << 8 | sealed[26] << 16 | static_cast<std::size_t>(sealed[27]) << 24;
  const std::size_t header = colrio::codec::kBlobHeaderSize;
  if (payload_size <= size - header)
    put_u32(&sealed[28], colrio::codec::crc32(sealed.data() + header, payload_size));
  put_u32(&sealed[32], colrio::codec::crc32(sealed.data(), 32));
  check_blob(sealed.data(), sealed.size());
  return 0;
}
