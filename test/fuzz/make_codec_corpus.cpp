// Writes the seed corpus of codec_fuzz: a few small valid blobs of every codec and one blob for
// each kind of corruption the decoder must reject. Files named valid_* must decode
// (test/unit/codec/fuzz_corpus_test.cpp checks both kinds). Usage: colrio_codec_corpus OUT_DIR
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "colrio/codec/cloud_codec.hpp"
#include "colrio/codec/crc32.hpp"

namespace {

using namespace colrio;
using Bytes = std::vector<std::uint8_t>;

// A deterministic small scan-like cloud: a ring of points on a wall with intensity, time, ring.
geometry::PointCloud small_cloud(int n) {
  geometry::PointCloud cloud;
  for (int i = 0; i < n; ++i) {
    const double angle = 0.21 * i;
    cloud.xyz.emplace_back(static_cast<float>(8 * std::cos(angle)),
                           static_cast<float>(8 * std::sin(angle)),
                           static_cast<float>(0.1 * (i % 16) - 0.8));
    cloud.intensity.push_back(static_cast<float>((37 * i) % 256));
    cloud.time.push_back(static_cast<float>(1e-4 * i));
    cloud.ring.push_back(static_cast<std::uint16_t>(i % 16));
  }
  return cloud;
}

void put_u32(Bytes& blob, std::size_t offset, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) blob[offset + i] = static_cast<std::uint8_t>(v >> (8 * i));
}
void reseal_header(Bytes& blob) { put_u32(blob, 32, codec::crc32(blob.data(), 32)); }

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: colrio_codec_corpus OUT_DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  bool ok = true;
  const auto write = [&](const std::string& name, const Bytes& blob) {
    std::ofstream out(dir + "/" + name, std::ios::binary);
    out.write(reinterpret_cast<const char*>(blob.data()),
              static_cast<std::streamsize>(blob.size()));
    if (!out) {
      std::fprintf(stderr, "colrio_codec_corpus: cannot write %s/%s\n", dir.c_str(), name.c_str());
      ok = false;
    }
  };
  const geometry::PointCloud cloud = small_cloud(60);
  codec::EncodeOptions all;
  all.keep_time = all.keep_ring = true;
  codec::EncodeOptions lossless = all, raw = all;
  lossless.codec = codec::Codec::kLossless;
  raw.codec = codec::Codec::kRawFloat32;

  const Bytes quantized = codec::encode_cloud(cloud, all);
  write("valid_quantized_all_channels", quantized);
  write("valid_quantized_xyz_intensity", codec::encode_cloud(cloud, codec::EncodeOptions{}));
  write("valid_quantized_empty", codec::encode_cloud(geometry::PointCloud{}, all));
  write("valid_quantized_one_point", codec::encode_cloud(small_cloud(1), all));
  write("valid_lossless", codec::encode_cloud(small_cloud(20), lossless));
  write("valid_raw", codec::encode_cloud(small_cloud(10), raw));

  write("corrupt_truncated_header", Bytes(quantized.begin(), quantized.begin() + 20));
  write("corrupt_truncated_payload", Bytes(quantized.begin(), quantized.end() - 5));
  Bytes bad = quantized;
  bad[0] = 'X';
  write("corrupt_magic", bad);
  bad = quantized;
  bad[4] = 9;
  reseal_header(bad);
  write("corrupt_version", bad);
  bad = quantized;
  bad[5] = 7;
  reseal_header(bad);
  write("corrupt_codec", bad);
  bad = quantized;
  bad[quantized.size() / 2] ^= 0x10;
  write("corrupt_payload_bit", bad);
  bad = quantized;
  put_u32(bad, 16, 0x7FFFFFFF);
  reseal_header(bad);
  write("corrupt_huge_count", bad);
  return ok ? 0 : 1;
}
