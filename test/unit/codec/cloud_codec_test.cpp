// Round trips of the three cloud codecs, encoder input checks, and the decoder's rejection of
// every kind of corrupt blob.
#include "colrio/codec/cloud_codec.hpp"

#include <gtest/gtest.h>
#include <zstd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>

#include "colrio/codec/crc32.hpp"
#include "colrio/io/pcd.hpp"

namespace colrio::codec {
namespace {

using geometry::PointCloud;

PointCloud random_cloud(std::size_t n, unsigned seed, bool with_time = true,
                        bool with_ring = true) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> coordinate(-80.f, 80.f);
  std::uniform_int_distribution<int> intensity(0, 255);
  std::uniform_real_distribution<float> time(0.f, 0.1f);
  std::uniform_int_distribution<int> ring(0, 15);
  PointCloud cloud;
  for (std::size_t i = 0; i < n; ++i) {
    cloud.xyz.emplace_back(coordinate(rng), coordinate(rng), coordinate(rng) / 8);
    cloud.intensity.push_back(static_cast<float>(intensity(rng)));
    if (with_time) cloud.time.push_back(time(rng));
    if (with_ring) cloud.ring.push_back(static_cast<std::uint16_t>(ring(rng)));
  }
  return cloud;
}

// Half a step, plus half a float ulp from rounding the decoded value (at most |value| + step/2).
double error_bound(double step, float value) {
  const float largest = static_cast<float>(std::abs(value) + step / 2);
  return step / 2 +
         0.5 * (std::nextafter(largest, std::numeric_limits<float>::infinity()) - largest);
}

double difference(float a, float b) { return std::abs(static_cast<double>(a) - b); }

void expect_quantized_round_trip(const PointCloud& input, const EncodeOptions& options) {
  std::vector<std::uint32_t> match;
  const auto blob = encode_cloud(input, options, &match);
  const PointCloud out = decode_cloud(blob);
  ASSERT_EQ(out.size(), input.size());
  ASSERT_EQ(match.size(), input.size());
  std::vector<std::uint32_t> sorted = match;
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t i = 0; i < sorted.size(); ++i) ASSERT_EQ(sorted[i], i) << "not a permutation";
  ASSERT_EQ(out.has_intensity(), input.has_intensity());
  ASSERT_EQ(out.has_time(), options.keep_time && input.has_time());
  ASSERT_EQ(out.has_ring(), options.keep_ring && input.has_ring());
  for (std::size_t j = 0; j < out.size(); ++j) {
    const std::size_t i = match[j];
    for (int a = 0; a < 3; ++a)
      ASSERT_LE(difference(out.xyz[j][a], input.xyz[i][a]),
                error_bound(options.step_m, input.xyz[i][a]))
          << "point " << i << " axis " << a;
    if (out.has_intensity()) {
      const float expected =
          std::clamp(std::round(input.intensity[i] * 255 / options.intensity_max), 0.f, 255.f) *
          options.intensity_max / 255;
      EXPECT_NEAR(out.intensity[j], expected, 1e-4f * options.intensity_max);
    }
    if (out.has_time()) {
      EXPECT_LE(difference(out.time[j], input.time[i]), error_bound(kTimeStepS, input.time[i]));
    }
    if (out.has_ring()) {
      EXPECT_EQ(out.ring[j], input.ring[i]);
    }
  }
}

void expect_bit_exact(const PointCloud& a, const PointCloud& b) {
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(a.intensity.size(), b.intensity.size());
  ASSERT_EQ(a.time.size(), b.time.size());
  ASSERT_EQ(a.ring, b.ring);
  EXPECT_EQ(std::memcmp(a.xyz.data(), b.xyz.data(), a.size() * sizeof(Eigen::Vector3f)), 0);
  EXPECT_EQ(std::memcmp(a.intensity.data(), b.intensity.data(), a.intensity.size() * sizeof(float)),
            0);
  EXPECT_EQ(std::memcmp(a.time.data(), b.time.data(), a.time.size() * sizeof(float)), 0);
}

EncodeOptions with_codec(Codec codec, bool keep_all = true) {
  EncodeOptions o;
  o.codec = codec;
  o.keep_time = o.keep_ring = keep_all;
  return o;
}

TEST(Crc32, KnownCheckValue) {
  const std::string text = "123456789";
  EXPECT_EQ(crc32(reinterpret_cast<const std::uint8_t*>(text.data()), text.size()), 0xCBF43926u);
  // Continuing over two pieces gives the CRC of the whole.
  const auto* bytes = reinterpret_cast<const std::uint8_t*>(text.data());
  EXPECT_EQ(crc32(bytes + 4, 5, crc32(bytes, 4)), 0xCBF43926u);
  const std::string fox = "The quick brown fox jumps over the lazy dog";  // 43 bytes: 5 x 8 + 3
  const auto* fox_bytes = reinterpret_cast<const std::uint8_t*>(fox.data());
  EXPECT_EQ(crc32(fox_bytes, fox.size()), 0x414FA339u);
  for (std::size_t cut = 0; cut <= fox.size(); ++cut)
    EXPECT_EQ(crc32(fox_bytes + cut, fox.size() - cut, crc32(fox_bytes, cut)), 0x414FA339u) << cut;
}

TEST(CloudCodec, QuantizedRandomRoundTripAllChannels) {
  EncodeOptions o = with_codec(Codec::kQuantized);
  expect_quantized_round_trip(random_cloud(5000, 1), o);
  o.step_m = 0.002f;
  expect_quantized_round_trip(random_cloud(3000, 2), o);
  o.step_m = 0.25f;
  expect_quantized_round_trip(random_cloud(3000, 3), o);
}

TEST(CloudCodec, QuantizedDropsTimeAndRingUnlessAsked) {
  const PointCloud cloud = random_cloud(500, 4);
  const auto blob = encode_cloud(cloud, EncodeOptions{});
  const BlobInfo info = inspect_blob(blob.data(), blob.size());
  EXPECT_TRUE(info.has_intensity);
  EXPECT_FALSE(info.has_time);
  EXPECT_FALSE(info.has_ring);
  expect_quantized_round_trip(cloud, EncodeOptions{});
  // Asking for a channel the cloud does not have keeps nothing.
  EncodeOptions o = with_codec(Codec::kQuantized);
  expect_quantized_round_trip(random_cloud(300, 5, false, false), o);
}

TEST(CloudCodec, QuantizedIntensityMapping) {
  PointCloud cloud;
  for (int i = 0; i < 256; ++i) {
    cloud.xyz.emplace_back(0.1f * i, 0, 0);
    cloud.intensity.push_back(static_cast<float>(i));
  }
  // VLP-16 intensities 0..255 survive exactly with the default mapping.
  const PointCloud out = decode_cloud(encode_cloud(cloud, EncodeOptions{}));
  std::vector<float> decoded = out.intensity, expected = cloud.intensity;
  std::sort(decoded.begin(), decoded.end());
  EXPECT_EQ(decoded, expected);
  // A 16-bit sensor maps 0..65535 onto the codes; out-of-range values saturate.
  EncodeOptions wide;
  wide.intensity_max = 65535.f;
  PointCloud bright = cloud;
  for (auto& v : bright.intensity) v *= 257.f;
  bright.intensity[0] = -5.f;
  bright.intensity[1] = 1e6f;
  const PointCloud out_wide = decode_cloud(encode_cloud(bright, wide));
  const auto [lo, hi] = std::minmax_element(out_wide.intensity.begin(), out_wide.intensity.end());
  EXPECT_EQ(*lo, 0.f);
  EXPECT_FLOAT_EQ(*hi, 65535.f);
  expect_quantized_round_trip(bright, wide);
}

TEST(CloudCodec, QuantizedOrdersPointsByLocality) {
  // Shuffled points on a line come back sorted along it (Morton order on one axis is that axis).
  PointCloud cloud;
  for (int i = 0; i < 100; ++i)
    cloud.xyz.emplace_back(static_cast<float>((i * 37) % 100), 1.f, 2.f);
  const PointCloud out = decode_cloud(encode_cloud(cloud, EncodeOptions{}));
  for (std::size_t i = 1; i < out.size(); ++i) EXPECT_LT(out.xyz[i - 1].x(), out.xyz[i].x());
}

TEST(CloudCodec, LosslessIsBitExactInInputOrder) {
  PointCloud cloud = random_cloud(4000, 6);
  cloud.xyz[0] = {-0.f, std::numeric_limits<float>::denorm_min(),
                  std::numeric_limits<float>::max()};
  cloud.xyz[1] = {std::numeric_limits<float>::lowest(), 1e-30f, -1e30f};
  cloud.ring[2] = 65535;
  std::vector<std::uint32_t> order;
  expect_bit_exact(decode_cloud(encode_cloud(cloud, with_codec(Codec::kLossless), &order)), cloud);
  for (std::size_t i = 0; i < order.size(); ++i) ASSERT_EQ(order[i], i);
  expect_bit_exact(decode_cloud(encode_cloud(cloud, with_codec(Codec::kRawFloat32))), cloud);
}

TEST(CloudCodec, RawFloat32Is16BytesPerPoint) {
  const PointCloud cloud = random_cloud(1000, 7);
  const auto blob = encode_cloud(cloud, with_codec(Codec::kRawFloat32, false));
  EXPECT_EQ(blob.size(), kBlobHeaderSize + 16 * cloud.size());
  const auto with_channels = encode_cloud(cloud, with_codec(Codec::kRawFloat32));
  EXPECT_EQ(with_channels.size(), kBlobHeaderSize + 22 * cloud.size());
}

TEST(CloudCodec, EmptyAndSinglePointClouds) {
  for (Codec codec : {Codec::kRawFloat32, Codec::kLossless, Codec::kQuantized}) {
    SCOPED_TRACE(static_cast<int>(codec));
    const PointCloud empty;
    const auto blob = encode_cloud(empty, with_codec(codec));
    EXPECT_EQ(inspect_blob(blob.data(), blob.size()).point_count, 0u);
    EXPECT_TRUE(decode_cloud(blob).empty());

    PointCloud one;
    one.xyz.emplace_back(1.234f, -5.678f, 0.009f);
    one.intensity.push_back(42.f);
    one.time.push_back(0.05f);
    one.ring.push_back(7);
    const PointCloud out = decode_cloud(encode_cloud(one, with_codec(codec)));
    ASSERT_EQ(out.size(), 1u);
    if (codec == Codec::kQuantized)
      expect_quantized_round_trip(one, with_codec(codec));
    else
      expect_bit_exact(out, one);
  }
}

TEST(CloudCodec, ExtremeCoordinatesAtTheStep) {
  const EncodeOptions o;  // 1 cm: representable from -2^20 cm to 2^20 - 1 cm
  const float limit = kMaxQuantizedCoordinate * o.step_m;
  PointCloud edge;
  edge.xyz = {{limit - 0.01f, -(limit - 0.01f), 0.f}, {0.f, 0.f, -(limit - 0.01f)}};
  expect_quantized_round_trip(edge, o);
  // Both ends of the 21-bit range exactly (the fuzzer found the encoder refusing the lower end,
  // which the decoder produces).
  PointCloud ends;
  ends.xyz = {{kMinQuantizedCoordinate * o.step_m, kMaxQuantizedCoordinate * o.step_m, 0.f}};
  expect_quantized_round_trip(ends, o);
  const PointCloud ends_out = decode_cloud(encode_cloud(ends, o));
  EXPECT_EQ(decode_cloud(encode_cloud(ends_out, o)).xyz, ends_out.xyz);

  for (float bad : {limit + 1.f, -(limit + 1.f), 1e9f, std::numeric_limits<float>::max()}) {
    PointCloud cloud = random_cloud(10, 8);
    cloud.xyz[3].y() = bad;
    try {
      encode_cloud(cloud, o);
      ADD_FAILURE() << "no error for y = " << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("point 3: y"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("representable"), std::string::npos) << e.what();
    }
  }
  // The same point is fine at a coarser step, and in the float codecs.
  PointCloud far;
  far.xyz = {{2e4f, -3e4f, 1e5f}};
  EncodeOptions coarse;
  coarse.step_m = 0.1f;
  expect_quantized_round_trip(far, coarse);
  EXPECT_THROW(encode_cloud(far, o), std::invalid_argument);
  expect_bit_exact(decode_cloud(encode_cloud(far, with_codec(Codec::kLossless))), far);
}

TEST(CloudCodec, EncodeRejectsNonFiniteValues) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  for (Codec codec : {Codec::kRawFloat32, Codec::kLossless, Codec::kQuantized}) {
    PointCloud cloud = random_cloud(20, 9);
    cloud.xyz[11].z() = nan;
    EXPECT_THROW(
        {
          try {
            encode_cloud(cloud, with_codec(codec));
          } catch (const std::invalid_argument& e) {
            EXPECT_NE(std::string(e.what()).find("point 11: z"), std::string::npos) << e.what();
            throw;
          }
        },
        std::invalid_argument);
    cloud = random_cloud(20, 9);
    cloud.intensity[4] = inf;
    EXPECT_THROW(encode_cloud(cloud, with_codec(codec)), std::invalid_argument);
    cloud = random_cloud(20, 9);
    cloud.time[5] = nan;
    EXPECT_THROW(encode_cloud(cloud, with_codec(codec)), std::invalid_argument);
    // A NaN in a channel that is not kept does not matter.
    EXPECT_NO_THROW(encode_cloud(cloud, with_codec(codec, false)));
  }
}

TEST(CloudCodec, EncodeRejectsInconsistentChannelsAndBadOptions) {
  PointCloud cloud = random_cloud(20, 10);
  cloud.intensity.pop_back();
  EXPECT_THROW(encode_cloud(cloud, EncodeOptions{}), std::invalid_argument);
  cloud = random_cloud(20, 10);
  for (float step : {0.f, -0.01f, 1e-7f, 2e3f, std::numeric_limits<float>::quiet_NaN()}) {
    EncodeOptions o;
    o.step_m = step;
    EXPECT_THROW(encode_cloud(cloud, o), std::invalid_argument) << step;
  }
  EncodeOptions o;
  o.intensity_max = 0.f;
  EXPECT_THROW(encode_cloud(cloud, o), std::invalid_argument);
  o = EncodeOptions{};
  o.codec = static_cast<Codec>(9);
  EXPECT_THROW(encode_cloud(cloud, o), std::invalid_argument);
  cloud = random_cloud(20, 10);
  cloud.time[3] = 9.f;  // beyond the +-8.39 s in which a float holds 1 us
  EXPECT_THROW(encode_cloud(cloud, with_codec(Codec::kQuantized)), std::invalid_argument);
}

TEST(CloudCodec, QuantizedTimeAtTheEdgeOfItsRange) {
  PointCloud cloud = random_cloud(50, 13);
  cloud.time[0] = -8.3f;
  cloud.time[1] = 8.3f;
  cloud.time[2] = 0.f;
  cloud.time[3] = 8.1234567f;  // not near a whole microsecond
  cloud.time[4] = 3.0000005f;
  expect_quantized_round_trip(cloud, with_codec(Codec::kQuantized));
}

TEST(CloudCodec, InspectReportsTheHeader) {
  const PointCloud cloud = random_cloud(777, 11);
  EncodeOptions o = with_codec(Codec::kQuantized);
  o.step_m = 0.02f;
  const auto blob = encode_cloud(cloud, o);
  const BlobInfo info = inspect_blob(blob.data(), blob.size());
  EXPECT_EQ(info.codec, Codec::kQuantized);
  EXPECT_EQ(info.step_m, 0.02f);
  EXPECT_EQ(info.point_count, 777u);
  EXPECT_TRUE(info.has_intensity && info.has_time && info.has_ring);
  EXPECT_EQ(info.intensity_max, 255.f);
  EXPECT_EQ(info.size_bytes, blob.size());
  EXPECT_EQ(inspect_blob(blob.data(), blob.size(), 777).point_count, 777u);
}

// ---- decoder rejection -------------------------------------------------------------------------

std::string decode_error(const std::vector<std::uint8_t>& blob, std::size_t max_points = 1u << 22) {
  try {
    decode_cloud(blob.data(), blob.size(), max_points);
  } catch (const DecodeError& e) {
    return e.what();
  }
  return "";
}

void put_u32(std::vector<std::uint8_t>& blob, std::size_t offset, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) blob[offset + i] = static_cast<std::uint8_t>(v >> (8 * i));
}
// Recomputes the header CRC so a test reaches the check after it.
void reseal_header(std::vector<std::uint8_t>& blob) { put_u32(blob, 32, crc32(blob.data(), 32)); }

std::vector<std::vector<std::uint8_t>> sample_blobs() {
  const PointCloud cloud = random_cloud(300, 12);
  return {encode_cloud(cloud, with_codec(Codec::kRawFloat32)),
          encode_cloud(cloud, with_codec(Codec::kLossless)),
          encode_cloud(cloud, with_codec(Codec::kQuantized))};
}

TEST(CloudDecoder, RejectsTruncationAtEveryHeaderOffsetAndInThePayload) {
  for (const auto& blob : sample_blobs()) {
    for (std::size_t size = 0; size < kBlobHeaderSize; ++size) {
      const std::vector<std::uint8_t> cut(blob.begin(), blob.begin() + size);
      EXPECT_NE(decode_error(cut).find("truncated"), std::string::npos) << size;
      EXPECT_THROW(inspect_blob(cut.data(), cut.size()), DecodeError) << size;
    }
    for (std::size_t size :
         {kBlobHeaderSize, kBlobHeaderSize + 1, blob.size() / 2, blob.size() - 1}) {
      const std::vector<std::uint8_t> cut(blob.begin(), blob.begin() + size);
      EXPECT_NE(decode_error(cut).find("truncated"), std::string::npos) << size;
    }
    std::vector<std::uint8_t> longer = blob;
    longer.push_back(0);
    EXPECT_NE(decode_error(longer).find("trailing"), std::string::npos);
  }
  EXPECT_THROW(decode_cloud(nullptr, 0), DecodeError);
}

TEST(CloudDecoder, FlippedPayloadBitsFailTheChecksum) {
  for (const auto& blob : sample_blobs()) {
    for (std::size_t offset = kBlobHeaderSize; offset < blob.size(); offset += 7) {
      std::vector<std::uint8_t> bad = blob;
      bad[offset] ^= static_cast<std::uint8_t>(1u << (offset % 8));
      EXPECT_NE(decode_error(bad).find("payload checksum"), std::string::npos) << offset;
      EXPECT_NO_THROW(inspect_blob(bad.data(), bad.size()));  // the header is intact
    }
  }
}

TEST(CloudDecoder, FlippedHeaderBitsAreRejected) {
  for (const auto& blob : sample_blobs()) {
    for (std::size_t bit = 0; bit < 8 * kBlobHeaderSize; ++bit) {
      std::vector<std::uint8_t> bad = blob;
      bad[bit / 8] ^= static_cast<std::uint8_t>(1u << (bit % 8));
      EXPECT_THROW(inspect_blob(bad.data(), bad.size()), DecodeError) << bit;
      EXPECT_FALSE(decode_error(bad).empty()) << bit;
    }
  }
}

TEST(CloudDecoder, RejectsWrongMagicVersionCodecAndFlags) {
  const auto blob = sample_blobs()[2];
  auto bad = blob;
  bad[0] = 'X';
  EXPECT_NE(decode_error(bad).find("magic"), std::string::npos);
  // Header fields set to values this decoder does not know, with a valid header checksum.
  struct Field {
    std::size_t offset;
    std::uint8_t value;
    const char* error;
  };
  for (const Field& f :
       {Field{4, 2, "version 2"}, Field{5, 3, "unknown codec id 3"}, Field{6, 0x17, "flags"},
        Field{7, 1, "reserved"}, Field{11, 0xFF, "step"}}) {  // byte 11 = 0xFF: step is a NaN
    bad = blob;
    bad[f.offset] = f.value;
    reseal_header(bad);
    EXPECT_NE(decode_error(bad).find(f.error), std::string::npos) << decode_error(bad);
  }
}

TEST(CloudDecoder, RejectsOversizedAndInconsistentCounts) {
  const auto blobs = sample_blobs();
  // The point limit is the caller's.
  EXPECT_NE(decode_error(blobs[2], 299).find("more than the limit 299"), std::string::npos);
  EXPECT_TRUE(decode_error(blobs[2], 300).empty());
  for (const auto& blob : blobs) {
    // A huge count is rejected from the header alone, before anything is allocated.
    auto bad = blob;
    put_u32(bad, 16, 0xFFFFFFFFu);
    reseal_header(bad);
    EXPECT_NE(decode_error(bad).find("more than the limit"), std::string::npos);
    // A count that disagrees with the declared payload size.
    bad = blob;
    put_u32(bad, 16, 301);
    reseal_header(bad);
    EXPECT_FALSE(decode_error(bad).empty());
    // Decompressed size larger than the count allows (a decompression bomb).
    bad = blob;
    put_u32(bad, 20, 300u * 64u);
    reseal_header(bad);
    EXPECT_NE(decode_error(bad).find("declared payload size"), std::string::npos);
  }
}

TEST(CloudDecoder, RejectsAResealedPayloadThatLies) {
  // A payload with a valid checksum but a zstd frame of the wrong size, or one that is not zstd.
  const auto blob = sample_blobs()[2];
  auto bad = blob;
  std::uint32_t raw_size = 0;
  for (int i = 0; i < 4; ++i) raw_size |= static_cast<std::uint32_t>(blob[20 + i]) << (8 * i);
  put_u32(bad, 20, raw_size + 1);  // still plausible for 300 points, but not what the frame holds
  reseal_header(bad);
  EXPECT_NE(decode_error(bad).find("zstd frames hold"), std::string::npos);

  std::vector<std::uint8_t> garbage(kBlobHeaderSize + 50, 0xAB);
  std::copy(blob.begin(), blob.begin() + kBlobHeaderSize, garbage.begin());
  put_u32(garbage, 24, 50);
  put_u32(garbage, 28, crc32(garbage.data() + kBlobHeaderSize, 50));
  reseal_header(garbage);
  EXPECT_NE(decode_error(garbage).find("zstd"), std::string::npos);
}

// A kQuantized blob (xyz only, 1 cm) around arbitrary decompressed stream bytes, as one valid
// zstd frame with valid checksums: reaches the stream decoder with whatever `streams` hold.
std::vector<std::uint8_t> quantized_blob_with_streams(std::uint32_t points,
                                                      const std::vector<std::uint8_t>& streams) {
  std::vector<std::uint8_t> frame(ZSTD_compressBound(streams.size()));
  frame.resize(ZSTD_compress(frame.data(), frame.size(), streams.data(), streams.size(), 3));
  std::vector<std::uint8_t> blob = {'C', 'L', 'R', 'C', kBlobVersion, 2, 0, 0};
  blob.resize(kBlobHeaderSize);
  float step = 0.01f;
  std::uint32_t step_bits;
  std::memcpy(&step_bits, &step, 4);
  put_u32(blob, 8, step_bits);
  put_u32(blob, 16, points);
  put_u32(blob, 20, static_cast<std::uint32_t>(streams.size()));
  put_u32(blob, 24, static_cast<std::uint32_t>(frame.size()));
  put_u32(blob, 28, crc32(frame.data(), frame.size()));
  reseal_header(blob);
  blob.insert(blob.end(), frame.begin(), frame.end());
  return blob;
}

TEST(CloudDecoder, RejectsInconsistentQuantizedStreams) {
  // Sanity: well-formed streams decode (three points, key deltas 0, 0 and 1: the most negative
  // corner twice, then the next cell along x).
  EXPECT_EQ(decode_cloud(quantized_blob_with_streams(3, {0, 0, 1})).size(), 3u);
  const std::pair<std::vector<std::uint8_t>, const char*> cases[] = {
      {{63, 63, 63, 0xFF, 0xFF}, "truncated in key bit stream"},  // needs 186 key bits
      {{0, 0, 0, 0xAA, 0xBB}, "unused bytes"},                    // bytes after the last stream
      {{64, 0, 0}, "at most 63"},                                 // impossible bit length
      {{3, 0, 0, 0xC1}, "not zero"},                              // padding bits set
  };
  for (const auto& [streams, error] : cases)
    EXPECT_NE(decode_error(quantized_blob_with_streams(3, streams)).find(error), std::string::npos)
        << error << ": " << decode_error(quantized_blob_with_streams(3, streams));
  // Two deltas that together pass the largest 63-bit key.
  std::vector<std::uint8_t> overflow = {63, 63};
  overflow.insert(overflow.end(), 16, 0xFF);  // 2 x 62 bits, then 4 zero padding bits
  overflow.back() = 0xF0;
  EXPECT_NE(decode_error(quantized_blob_with_streams(2, overflow)).find("63-bit key range"),
            std::string::npos)
      << decode_error(quantized_blob_with_streams(2, overflow));
}

TEST(CloudDecoder, RejectsNonFiniteFloatsBehindAValidChecksum) {
  // kRawFloat32 stores the floats as they are: write a NaN into x of point 2 and reseal.
  PointCloud cloud = random_cloud(5, 14);
  auto blob = encode_cloud(cloud, with_codec(Codec::kRawFloat32));
  const std::size_t record = 22, x2 = kBlobHeaderSize + 2 * record;
  put_u32(blob, x2, 0x7FC00000u);
  put_u32(blob, 28, crc32(blob.data() + kBlobHeaderSize, blob.size() - kBlobHeaderSize));
  reseal_header(blob);
  EXPECT_NE(decode_error(blob).find("point 2: x is not finite"), std::string::npos)
      << decode_error(blob);
}

// ---- real scans
// ----------------------------------------------------------------------------------

TEST(CloudCodec, RealScansRoundTrip) {
  for (const char* name : {"251370668.pcd", "251371071.pcd"}) {
    const PointCloud scan = io::read_pcd(std::string(COLRIO_SHARED_DATA) + "/scans/" + name);
    ASSERT_GT(scan.size(), 60000u);
    ASSERT_TRUE(scan.has_intensity());
    expect_quantized_round_trip(scan, EncodeOptions{});
    const auto lossless = encode_cloud(scan, with_codec(Codec::kLossless));
    expect_bit_exact(decode_cloud(lossless), scan);
    // A real scan compresses: 1 cm quantised well under the 16 bytes per point of raw float32.
    const auto quantized = encode_cloud(scan, EncodeOptions{});
    EXPECT_LT(quantized.size(), 16 * scan.size() / 4) << name;
    EXPECT_LT(lossless.size(), 16 * scan.size()) << name;
  }
}

}  // namespace
}  // namespace colrio::codec
