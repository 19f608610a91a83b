#pragma once
// Place descriptors (Scan Context style matrices) quantised to 8 bits for the Keyframe message.
//
// Element order is row-major, always: values[r * cols + c] is row r, column c, on both sides
// (for Scan Context: row = ring, column = sector). The mapping is code = round(v / scale) with
// scale = max(v) / 255, decoded as code * scale, so the error per element is at most scale / 2
// and 0 (an empty bin) stays exactly 0. Descriptors are non-negative (bin heights above the
// sensor-height offset, occupancy ratios): negative elements are stored as 0.
#include <cstdint>
#include <vector>

#include "colrio/codec/decode_error.hpp"

namespace colrio::codec {

struct QuantizedDescriptor {
  std::uint16_t rows = 0, cols = 0;
  float scale = 0;                   ///< descriptor units per code step; 0 if all elements are 0
  std::vector<std::uint8_t> values;  ///< rows * cols codes, row-major
};

/// Throws std::invalid_argument on a NaN/inf element (naming its row and column) or a null
/// pointer with a non-zero size.
QuantizedDescriptor quantize_descriptor(const float* values_row_major, std::uint16_t rows,
                                        std::uint16_t cols);

/// Row-major floats. Throws DecodeError if values.size() != rows * cols or scale is negative or
/// not finite (the struct arrives from the network).
std::vector<float> dequantize_descriptor(const QuantizedDescriptor& descriptor);

}  // namespace colrio::codec
