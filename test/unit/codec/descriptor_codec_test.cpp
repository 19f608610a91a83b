// 8-bit place descriptors: row-major order, bounded error, exact zeros, and input checks.
#include "colrio/codec/descriptor_codec.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

namespace colrio::codec {
namespace {

TEST(DescriptorCodec, RoundTripWithinHalfAStepInRowMajorOrder) {
  constexpr std::uint16_t rows = 20, cols = 60;  // Scan Context: rings x sectors
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> height(0.f, 6.f);
  std::vector<float> d(rows * cols);
  for (auto& v : d) v = height(rng);
  d[0] = 0.f;             // empty bin
  d[1 * cols + 2] = 9.f;  // the maximum, at row 1, column 2
  const QuantizedDescriptor q = quantize_descriptor(d.data(), rows, cols);
  EXPECT_EQ(q.rows, rows);
  EXPECT_EQ(q.cols, cols);
  EXPECT_FLOAT_EQ(q.scale, 9.f / 255);
  ASSERT_EQ(q.values.size(), d.size());
  EXPECT_EQ(q.values[1 * cols + 2], 255);  // row-major: index r * cols + c
  EXPECT_EQ(q.values[0], 0);
  const std::vector<float> back = dequantize_descriptor(q);
  ASSERT_EQ(back.size(), d.size());
  EXPECT_EQ(back[0], 0.f);
  for (std::size_t k = 0; k < d.size(); ++k)
    EXPECT_LE(std::abs(back[k] - d[k]), q.scale / 2 * 1.0001f) << k;
}

TEST(DescriptorCodec, NonSquareOrderIsNotTransposed) {
  // 2 x 3: element (r, c) = 10 r + c. A column-major reader would see (1, 0) at index 1.
  const float d[] = {0, 1, 2, 10, 11, 12};
  const std::vector<float> back = dequantize_descriptor(quantize_descriptor(d, 2, 3));
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(back[r * 3 + c], 10 * r + c, 12.f / 255);
}

TEST(DescriptorCodec, AllZeroNegativeAndEmpty) {
  const std::vector<float> zeros(12, 0.f);
  const QuantizedDescriptor q = quantize_descriptor(zeros.data(), 3, 4);
  EXPECT_EQ(q.scale, 0.f);
  EXPECT_EQ(dequantize_descriptor(q), zeros);
  const float with_negative[] = {-1.f, 2.f};
  EXPECT_EQ(dequantize_descriptor(quantize_descriptor(with_negative, 1, 2))[0], 0.f);
  const QuantizedDescriptor empty = quantize_descriptor(nullptr, 0, 0);
  EXPECT_TRUE(dequantize_descriptor(empty).empty());
}

TEST(DescriptorCodec, RejectsBadInput) {
  std::vector<float> d(6, 1.f);
  d[4] = std::numeric_limits<float>::quiet_NaN();
  try {
    quantize_descriptor(d.data(), 2, 3);
    ADD_FAILURE() << "NaN accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("(1, 1)"), std::string::npos) << e.what();
  }
  d[4] = std::numeric_limits<float>::infinity();
  EXPECT_THROW(quantize_descriptor(d.data(), 2, 3), std::invalid_argument);
  EXPECT_THROW(quantize_descriptor(nullptr, 2, 3), std::invalid_argument);

  d[4] = 1.f;
  QuantizedDescriptor q = quantize_descriptor(d.data(), 2, 3);
  q.values.pop_back();
  EXPECT_THROW(dequantize_descriptor(q), DecodeError);
  q = quantize_descriptor(d.data(), 2, 3);
  q.cols = 4;
  EXPECT_THROW(dequantize_descriptor(q), DecodeError);
  q = quantize_descriptor(d.data(), 2, 3);
  q.scale = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(dequantize_descriptor(q), DecodeError);
  q.scale = -1.f;
  EXPECT_THROW(dequantize_descriptor(q), DecodeError);
}

}  // namespace
}  // namespace colrio::codec
