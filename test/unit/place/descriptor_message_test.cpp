// The descriptor in the Keyframe message: robot encode, server decode, same element order, same
// distances; malformed messages are DecodeErrors the server can keep aside.
#include <cmath>
#include <limits>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "colrio/place/alignment.hpp"
#include "colrio/place/descriptor_message.hpp"

namespace colrio::place {
namespace {

// Random sparse descriptor: about half the bins occupied, heights 0.3 .. 20 (a street scene).
ScanContext random_descriptor(unsigned seed, int rings = 20, int sectors = 60) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> height(0.3f, 20.0f);
  std::bernoulli_distribution occupied(0.5);
  std::vector<float> v(static_cast<std::size_t>(rings) * sectors, 0.0f);
  for (float& x : v)
    if (occupied(rng)) x = height(rng);
  return ScanContext::from_row_major(rings, sectors, v);
}

TEST(DescriptorMessage, RoundTripKeepsElementOrderAndValues) {
  // A deliberately non-square shape: a transpose anywhere would put values in the wrong bins.
  ScanContextParams params;
  params.rings = 7;
  params.sectors = 13;
  std::vector<float> v(7 * 13);
  for (int r = 0; r < 7; ++r)
    for (int s = 0; s < 13; ++s) v[static_cast<std::size_t>(r) * 13 + s] = static_cast<float>(r * 100 + s);
  const ScanContext robot_side = ScanContext::from_row_major(7, 13, v);
  const codec::QuantizedDescriptor message = to_message(robot_side);
  EXPECT_EQ(message.rows, 7);
  EXPECT_EQ(message.cols, 13);
  ASSERT_EQ(message.values.size(), 91u);
  const ScanContext server_side = from_message(message, params);
  ASSERT_EQ(server_side.rings(), 7);
  ASSERT_EQ(server_side.sectors(), 13);
  for (int r = 0; r < 7; ++r)
    for (int s = 0; s < 13; ++s)
      EXPECT_NEAR(server_side.at(r, s), robot_side.at(r, s), message.scale / 2 * 1.0001f) << r << ", " << s;
  // The keys are recomputed on the server from the decoded matrix.
  EXPECT_NEAR(server_side.ring_key()[6], robot_side.ring_key()[6], message.scale);
  EXPECT_NEAR(server_side.sector_key()[12], robot_side.sector_key()[12], message.scale);
}

TEST(DescriptorMessage, QuantisationPreservesDistancesAndShifts) {
  const ScanContextParams params;
  double worst = 0.0;
  for (unsigned seed = 0; seed < 20; ++seed) {
    const ScanContext a = random_descriptor(seed), b = random_descriptor(seed + 100);
    // A rotated near-copy of a: the revisit case.
    std::vector<float> shifted(a.values().size());
    for (int r = 0; r < 20; ++r)
      for (int s = 0; s < 60; ++s) shifted[static_cast<std::size_t>(r) * 60 + (s + 17) % 60] = a.at(r, s) * 1.05f;
    const ScanContext c = ScanContext::from_row_major(20, 60, shifted);
    const ScanContext qa = from_message(to_message(a), params), qb = from_message(to_message(b), params),
                      qc = from_message(to_message(c), params);
    const Alignment exact_ab = align(a, b), quant_ab = align(qa, qb);
    const Alignment exact_ca = align(c, a), quant_ca = align(qc, qa);
    worst = std::max({worst, std::abs(double{exact_ab.distance} - quant_ab.distance),
                      std::abs(double{exact_ca.distance} - quant_ca.distance)});
    EXPECT_EQ(quant_ca.column_shift, 17);
    EXPECT_EQ(exact_ca.column_shift, 17);
  }
  // 8 bits over heights up to 20 m: a step of 8 cm, distances move by a few thousandths.
  EXPECT_LT(worst, 0.005);
}

TEST(DescriptorMessage, MalformedMessagesAreDecodeErrors) {
  const ScanContextParams params;
  const codec::QuantizedDescriptor good = to_message(random_descriptor(1));
  ASSERT_NO_THROW(from_message(good, params));

  codec::QuantizedDescriptor m = good;
  m.values.pop_back();  // truncated
  EXPECT_THROW(from_message(m, params), codec::DecodeError);
  m = good;
  m.scale = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(from_message(m, params), codec::DecodeError);
  m = good;
  m.scale = -1.0f;
  EXPECT_THROW(from_message(m, params), codec::DecodeError);
  m = good;
  m.rows = 60;  // transposed shape: same value count, wrong order
  m.cols = 20;
  try {
    from_message(m, params);
    FAIL() << "no exception";
  } catch (const codec::DecodeError& e) {
    EXPECT_NE(std::string(e.what()).find("60x20"), std::string::npos) << e.what();
  }
  m = codec::QuantizedDescriptor{};  // no descriptor at all (0x0)
  EXPECT_THROW(from_message(m, params), codec::DecodeError);

  std::string why;
  EXPECT_FALSE(try_from_message(m, params, &why).has_value());
  EXPECT_FALSE(why.empty());
  EXPECT_TRUE(try_from_message(good, params).has_value());

  EXPECT_THROW(to_message(ScanContext{}), std::invalid_argument);
}

}  // namespace
}  // namespace colrio::place
