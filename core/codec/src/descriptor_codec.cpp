#include "colrio/codec/descriptor_codec.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace colrio::codec {

QuantizedDescriptor quantize_descriptor(const float* values_row_major, std::uint16_t rows,
                                        std::uint16_t cols) {
  const std::size_t n = std::size_t{rows} * cols;
  if (n != 0 && values_row_major == nullptr)
    throw std::invalid_argument("quantize_descriptor: null values for a " + std::to_string(rows) +
                                "x" + std::to_string(cols) + " descriptor");
  float max_value = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const float v = values_row_major[k];
    if (!std::isfinite(v))
      throw std::invalid_argument("quantize_descriptor: element (" + std::to_string(k / cols) +
                                  ", " + std::to_string(k % cols) + ") is not finite");
    max_value = std::max(max_value, v);
  }
  QuantizedDescriptor q;
  q.rows = rows;
  q.cols = cols;
  q.scale = max_value / 255.f;
  q.values.resize(n, 0);
  if (q.scale > 0) {
    // Division by the stored float scale, so encoder and decoder agree on the step exactly.
    for (std::size_t k = 0; k < n; ++k) {
      const double code = std::nearbyint(values_row_major[k] / static_cast<double>(q.scale));
      q.values[k] = static_cast<std::uint8_t>(std::clamp(code, 0.0, 255.0));
    }
  }
  return q;
}

std::vector<float> dequantize_descriptor(const QuantizedDescriptor& d) {
  const std::size_t n = std::size_t{d.rows} * d.cols;
  if (d.values.size() != n)
    throw DecodeError("descriptor has " + std::to_string(d.values.size()) + " values, " +
                      std::to_string(d.rows) + "x" + std::to_string(d.cols) + " needs " +
                      std::to_string(n));
  if (!(std::isfinite(d.scale) && d.scale >= 0))
    throw DecodeError("descriptor scale " + std::to_string(d.scale) +
                      " is not a finite non-negative number");
  std::vector<float> out(n);
  for (std::size_t k = 0; k < n; ++k)
    out[k] = static_cast<float>(d.values[k] * static_cast<double>(d.scale));
  return out;
}

}  // namespace colrio::codec
