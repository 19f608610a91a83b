// Xsens MTData2 parsing: a message captured from an MTi-300, messages built here from the layout
// in xsens_mtdata2.hpp, and streams that are split, corrupted, truncated or random.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "byte_streams.hpp"
#include "sensor_frames.hpp"
#include "sensors/xsens_mtdata2.hpp"

namespace colrio::robot::sensors {
namespace {

using colrio::test::Bytes;
using colrio::test::from_hex;
using namespace colrio::test::xsens;
using colrio::test::concat;
using Samples = std::vector<XsensImuSample>;

Samples feed_all(XsensParser& parser, const Bytes& bytes) {
  Samples samples;
  parser.feed(bytes.data(), bytes.size(), samples);
  return samples;
}

void expect_accounted(const XsensParser& parser, std::size_t fed) {
  const XsensStats& s = parser.stats();
  EXPECT_EQ(s.bytes_accepted + s.bytes_skipped + parser.pending(), fed);
}

// Captured from an MTi-300 while shaken: Scottapotamas/xsens-mti, test/
// test_xsens_mti_parse_messages.c (commit 2d29bb8), test_parse_mdata2_shake_clipping, with the
// values MT Manager decoded for it.
const char* kMti300Message =
    "fa ff 36 8b 10 20 02 fb 85 10 60 04 01 a4 98 de 20 10 10 3f 2a 14 "
    "63 be d7 ef a7 3c de e5 08 3f 1d ce c9 40 20 0c c1 f2 46 c3 c1 ec "
    "e0 76 c2 8f 85 3f 40 10 0c bd 93 2c cc bd 92 0a 16 be 3a 6e ec 40 "
    "30 0c 42 51 94 64 c2 7b 5a 5a c1 cc c0 ae 80 20 0c 40 85 4d 6d c1 "
    "25 55 9e c0 90 8e 1f 80 30 10 3f 7f f8 98 3b aa 9e e5 bc 53 9e c0 "
    "bb b9 06 0c c0 20 0c 3e dc 74 39 be 75 2b 48 3f af 9a 3f 30 10 04 "
    "00 01 86 de e0 20 04 00 48 14 01 8e";

TEST(XsensMtData2, DecodesACapturedMti300Message) {
  XsensParser parser;
  const Bytes bytes = from_hex(kMti300Message);
  ASSERT_EQ(bytes.size(), 144u);
  const Samples samples = feed_all(parser, bytes);
  ASSERT_EQ(samples.size(), 1u);
  const XsensImuSample& s = samples[0];
  EXPECT_EQ(s.packet_counter, std::optional<std::uint16_t>(64389));
  EXPECT_EQ(s.sample_time_fine, std::optional<std::uint32_t>(27564254));
  EXPECT_FLOAT_EQ(static_cast<float>(s.accel.x()), -30.28455162f);
  EXPECT_FLOAT_EQ(static_cast<float>(s.accel.y()), -29.60960007f);
  EXPECT_FLOAT_EQ(static_cast<float>(s.accel.z()), -71.76024628f);
  EXPECT_FLOAT_EQ(static_cast<float>(s.gyro.x()), 4.16570139f);
  EXPECT_FLOAT_EQ(static_cast<float>(s.gyro.y()), -10.33340263f);
  EXPECT_FLOAT_EQ(static_cast<float>(s.gyro.z()), -4.51734877f);
  ASSERT_TRUE(s.orientation.has_value());
  EXPECT_FLOAT_EQ(static_cast<float>(s.orientation->w()), 0.66437358f);
  EXPECT_FLOAT_EQ(static_cast<float>(s.orientation->x()), -0.42175028f);
  EXPECT_FLOAT_EQ(static_cast<float>(s.orientation->z()), 0.61643654f);
  EXPECT_EQ(s.coordinates, XsensCoordinates::Enu);
  EXPECT_EQ(parser.stats().samples, 1u);
  EXPECT_EQ(parser.stats().bytes_accepted, 144u);
  EXPECT_EQ(parser.stats().unsupported_format, 0u);
}

TEST(XsensMtData2, DecodesFloat32AndFloat64Exactly) {
  const Bytes f32 = imu_message(7, 123456);
  const Bytes f64 = message(0x36, concat({packet(0x4023 | 0x4, f64s({0.1, -0.2, 9.80665})),
                                          packet(0x8023 | 0x4, f64s({1e-3, 2e-3, -3e-3})),
                                          packet(0x2013, f64s({0.5, 0.5, -0.5, 0.5}))}));
  XsensParser parser;
  const Samples samples = feed_all(parser, concat({f32, f64}));
  ASSERT_EQ(samples.size(), 2u);
  EXPECT_EQ(samples[0].packet_counter, std::optional<std::uint16_t>(7));
  EXPECT_EQ(samples[0].sample_time_fine, std::optional<std::uint32_t>(123456));
  EXPECT_EQ(samples[0].accel, Eigen::Vector3d(0.25, -0.5, 9.8125));
  EXPECT_EQ(samples[0].gyro, Eigen::Vector3d(0.001f, -0.002f, 0.5f));
  EXPECT_FALSE(samples[0].orientation.has_value());
  EXPECT_FALSE(samples[1].packet_counter.has_value());
  EXPECT_FALSE(samples[1].sample_time_fine.has_value());
  EXPECT_EQ(samples[1].accel, Eigen::Vector3d(0.1, -0.2, 9.80665));
  EXPECT_EQ(samples[1].gyro, Eigen::Vector3d(1e-3, 2e-3, -3e-3));
  EXPECT_EQ(samples[1].coordinates, XsensCoordinates::Ned);
  ASSERT_TRUE(samples[1].orientation.has_value());
  EXPECT_EQ(samples[1].orientation->w(), 0.5);
  EXPECT_EQ(samples[1].orientation->z(), 0.5);
}

TEST(XsensMtData2, ExtendedLengthMessage) {
  // An unknown 250-byte packet pushes the payload past 254 bytes: LEN = 0xFF + uint16.
  const Bytes payload = concat({packet(0x7777, Bytes(250, 0xAB)), counter_and_time(9, 10),
                                packet(0x4020, f32s({1, 2, 3})), packet(0x8020, f32s({4, 5, 6}))});
  const Bytes m = message(0x36, payload);
  ASSERT_EQ(m[3], 0xFF);
  XsensParser parser;
  const Samples samples = feed_all(parser, m);
  ASSERT_EQ(samples.size(), 1u);
  EXPECT_EQ(samples[0].gyro, Eigen::Vector3d(4, 5, 6));
  EXPECT_EQ(parser.stats().bytes_accepted, m.size());
}

TEST(XsensMtData2, SplitAtEveryBytePosition) {
  const Bytes stream = concat({imu_message(1, 100), from_hex(kMti300Message), imu_message(2, 200)});
  for (std::size_t split = 0; split <= stream.size(); ++split) {
    XsensParser parser;
    Samples samples;
    parser.feed(stream.data(), split, samples);
    parser.feed(stream.data() + split, stream.size() - split, samples);
    ASSERT_EQ(samples.size(), 3u) << "split at " << split;
    EXPECT_EQ(samples[0].packet_counter, std::optional<std::uint16_t>(1));
    EXPECT_EQ(samples[1].packet_counter, std::optional<std::uint16_t>(64389));
    EXPECT_EQ(samples[2].sample_time_fine, std::optional<std::uint32_t>(200));
    EXPECT_EQ(parser.stats().bytes_skipped, 0u);
    EXPECT_EQ(parser.pending(), 0u);
  }
  XsensParser bytewise;
  Samples samples;
  for (const std::uint8_t byte : stream) bytewise.feed(&byte, 1, samples);
  EXPECT_EQ(samples.size(), 3u);
}

TEST(XsensMtData2, GarbageAndOtherMessagesAreSkipped) {
  // False preambles (0xFA alone, 0xFA 0xFF with a length that runs into the next real message)
  // and a real GoToConfigAck (FA FF 31 00 D0), which is a valid message but not IMU data: it is
  // counted, and searched through like garbage since its checksum alone proves little.
  const Bytes garbage1 = {0x12, 0xFA, 0x00, 0xFA, 0xFF, 0x36, 0x05, 0x99};
  const Bytes ack = {0xFA, 0xFF, 0x31, 0x00, 0xD0};
  const Bytes garbage2 = {0xFA, 0xFA, 0xFF, 0x36, 0x02};
  const Bytes stream = concat({garbage1, imu_message(1, 100), ack, garbage2, imu_message(2, 200)});
  XsensParser parser;
  const Samples samples = feed_all(parser, stream);
  ASSERT_EQ(samples.size(), 2u);
  EXPECT_EQ(samples[1].packet_counter, std::optional<std::uint16_t>(2));
  EXPECT_EQ(parser.stats().other_messages, 1u);
  EXPECT_EQ(parser.stats().bytes_skipped, garbage1.size() + ack.size() + garbage2.size());
  EXPECT_GE(parser.stats().bad_checksum, 2u);
  EXPECT_EQ(parser.pending(), 0u);
  expect_accounted(parser, stream.size());
}

// The configuration exchange (xsens_commands.hpp) reads its answers through the parser: the other
// messages come out with their MID, payload and place among the samples, split anywhere.
TEST(XsensMtData2, OtherMessagesAreHandedOutInTheirPlace) {
  const Bytes ack = {0xFA, 0xFF, 0x31, 0x00, 0xD0};        // GoToConfigAck
  const Bytes error = {0xFA, 0xFF, 0x42, 0x01, 0x21, 0x9D};  // Error 0x21
  const Bytes stream = concat({imu_message(1, 100), ack, imu_message(2, 200), imu_message(3, 300), error});
  for (std::size_t split = 0; split <= stream.size(); ++split) {
    XsensParser parser;
    Samples samples;
    std::vector<XbusMessage> messages;
    parser.feed(stream.data(), split, samples, messages);
    parser.feed(stream.data() + split, stream.size() - split, samples, messages);
    ASSERT_EQ(samples.size(), 3u) << split;
    ASSERT_EQ(messages.size(), 2u) << split;
    EXPECT_EQ(messages[0].mid, 0x31);
    EXPECT_TRUE(messages[0].payload.empty());
    EXPECT_EQ(messages[0].samples_before, 1u);
    EXPECT_EQ(messages[1].mid, 0x42);
    EXPECT_EQ(messages[1].payload, Bytes{0x21});
    EXPECT_EQ(messages[1].samples_before, 3u);
    EXPECT_EQ(parser.stats().other_messages, 2u);
    expect_accounted(parser, stream.size());
  }
}

TEST(XsensMtData2, BadChecksumRejectsTheMessageAndKeepsTheNext) {
  Bytes bad = imu_message(1, 100);
  bad[20] ^= 0x10;
  const Bytes good = imu_message(2, 200);
  XsensParser parser;
  const Samples samples = feed_all(parser, concat({bad, good}));
  ASSERT_EQ(samples.size(), 1u);
  EXPECT_EQ(samples[0].packet_counter, std::optional<std::uint16_t>(2));
  EXPECT_EQ(parser.stats().bad_checksum, 1u);
  EXPECT_EQ(parser.stats().bytes_skipped, bad.size());
}

TEST(XsensMtData2, ImpossibleExtendedLengthIsRejected) {
  const Bytes bad = {0xFA, 0xFF, 0x36, 0xFF, 0x20, 0x00, 0x01, 0x02};  // 8192 > kXbusMaxPayload
  const Bytes good = imu_message(2, 200);
  XsensParser parser;
  const Samples samples = feed_all(parser, concat({bad, good}));
  ASSERT_EQ(samples.size(), 1u);
  EXPECT_EQ(parser.stats().bad_length, 1u);
  EXPECT_EQ(parser.pending(), 0u);
  expect_accounted(parser, bad.size() + good.size());
}

TEST(XsensMtData2, TruncatedMessageStaysPendingUntilComplete) {
  const Bytes m = imu_message(1, 100);
  XsensParser parser;
  Samples samples;
  parser.feed(m.data(), m.size() - 1, samples);
  EXPECT_TRUE(samples.empty());
  EXPECT_EQ(parser.pending(), m.size() - 1);
  parser.feed(&m.back(), 1, samples);
  EXPECT_EQ(samples.size(), 1u);
  EXPECT_EQ(parser.pending(), 0u);
}

TEST(XsensMtData2, FixedPointFormatsAreCountedNotDecoded) {
  // fp1220 acceleration: no usable accel, so no sample. fp1632 quaternion beside float32 IMU
  // vectors: the sample is kept without orientation.
  const Bytes fixed_accel = message(0x36, concat({packet(0x4021, Bytes(12, 0x01)),
                                                  packet(0x8020, f32s({0, 0, 1}))}));
  const Bytes fixed_quat = message(0x36, concat({packet(0x2012, Bytes(24, 0x01)),
                                                 packet(0x4020, f32s({0, 0, 9})),
                                                 packet(0x8020, f32s({0, 0, 1}))}));
  XsensParser parser;
  const Samples samples = feed_all(parser, concat({fixed_accel, fixed_quat}));
  ASSERT_EQ(samples.size(), 1u);
  EXPECT_FALSE(samples[0].orientation.has_value());
  EXPECT_EQ(parser.stats().unsupported_format, 2u);
  EXPECT_EQ(parser.stats().missing_imu, 1u);
}

TEST(XsensMtData2, MessagesWithoutAccelAndGyroAreNotSamples) {
  const Bytes no_gyro =
      message(0x36, concat({counter_and_time(1, 1), packet(0x4020, f32s({0, 0, 9}))}));
  const Bytes no_accel =
      message(0x36, concat({counter_and_time(2, 2), packet(0x8020, f32s({0, 0, 1}))}));
  const Bytes empty = message(0x36, {});
  XsensParser parser;
  EXPECT_TRUE(feed_all(parser, concat({no_gyro, no_accel, empty})).empty());
  EXPECT_EQ(parser.stats().missing_imu, 3u);
}

TEST(XsensMtData2, MalformedPacketsAndMixedCoordinatesAreRejected) {
  const Bytes imu = concat({packet(0x4020, f32s({0, 0, 9})), packet(0x8020, f32s({0, 0, 1}))});
  Bytes overrun = concat({imu, packet(0x1020, {0x00, 0x01})});
  overrun[overrun.size() - 3] = 0x09;  // the counter's size byte claims 9 bytes, 2 follow
  const Bytes wrong_size = concat({imu, packet(0x1060, {0x00, 0x01})});  // SampleTimeFine is 4
  const Bytes short_accel = concat({packet(0x4020, f32s({0, 9})), packet(0x8020, f32s({0, 0, 1}))});
  const Bytes dangling = concat({imu, Bytes{0x10}});  // one byte of a next packet header
  const Bytes mixed = concat({packet(0x4024, f32s({0, 0, 9})), packet(0x8028, f32s({0, 0, 1}))});
  XsensParser parser;
  Bytes stream;
  for (const Bytes* payload : std::initializer_list<const Bytes*>{
           &overrun, &wrong_size, &short_accel, &dangling, &mixed, &imu}) {
    const Bytes m = message(0x36, *payload);
    stream.insert(stream.end(), m.begin(), m.end());
  }
  const Samples samples = feed_all(parser, stream);
  ASSERT_EQ(samples.size(), 1u);
  EXPECT_EQ(parser.stats().bad_packets, 4u);
  EXPECT_EQ(parser.stats().unsupported_format, 1u);
}

TEST(XsensMtData2, NonFiniteValuesDropTheMessage) {
  const Bytes nan_accel = message(0x36, concat({packet(0x4020, f32s({0, std::nanf(""), 9})),
                                                packet(0x8020, f32s({0, 0, 1}))}));
  const Bytes inf_gyro = message(0x36, concat({packet(0x4023, f64s({0, 0, 9})),
                                               packet(0x8023, f64s({0, -INFINITY, 1}))}));
  XsensParser parser;
  const Samples samples = feed_all(parser, concat({nan_accel, inf_gyro, imu_message(3, 3)}));
  ASSERT_EQ(samples.size(), 1u);
  EXPECT_EQ(parser.stats().non_finite, 2u);
}

TEST(XsensMtData2, LongRandomStreamWithMessagesStaysBounded) {
  // 2 MB of random bytes, rich in false preambles, with real messages interleaved, fed in random
  // chunks: memory stays bounded, outputs are finite, and every real message is found.
  std::mt19937 rng(28);
  auto garbage = colrio::test::garbage_with_frames(rng, {0xFA, 0xFF}, 2'000'000, [](std::size_t i) {
    return imu_message(static_cast<std::uint16_t>(i), 0xC0FFEE);
  });
  Bytes& stream = garbage.bytes;
  const std::size_t planted = garbage.planted;
  // The line keeps flowing after the last message: a false header just before it, claiming a
  // long message, is resolved by the bytes that follow.
  stream.resize(stream.size() + kXbusMaxPayload + 7, 0x00);
  XsensParser parser;
  Samples samples;
  colrio::test::feed_in_random_chunks(rng, parser, stream, samples,
                                      [&] { ASSERT_LE(parser.pending(), kXbusMaxPayload + 7); });
  expect_accounted(parser, stream.size());
  std::size_t real = 0;
  for (const XsensImuSample& s : samples) {
    EXPECT_TRUE(s.accel.allFinite() && s.gyro.allFinite());
    if (s.orientation) {
      EXPECT_TRUE(s.orientation->coeffs().allFinite());
    }
    if (s.sample_time_fine == std::optional<std::uint32_t>(0xC0FFEE)) ++real;
  }
  EXPECT_EQ(real, planted);
  EXPECT_GT(parser.stats().bad_checksum, 0u);
}

}  // namespace
}  // namespace colrio::robot::sensors
