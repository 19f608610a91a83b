#include "colrio/place/descriptor_message.hpp"

#include <stdexcept>

namespace colrio::place {

codec::QuantizedDescriptor to_message(const ScanContext& descriptor) {
  if (descriptor.empty()) throw std::invalid_argument("place::to_message: empty descriptor");
  // ScanContext shapes are limited to uint16 (ScanContext::from_*), so the casts are exact.
  return codec::quantize_descriptor(descriptor.values().data(), static_cast<std::uint16_t>(descriptor.rings()),
                                    static_cast<std::uint16_t>(descriptor.sectors()));
}

ScanContext from_message(const codec::QuantizedDescriptor& message, const ScanContextParams& expected) {
  if (message.rows != expected.rings || message.cols != expected.sectors)
    throw codec::DecodeError("place descriptor is " + std::to_string(message.rows) + "x" +
                             std::to_string(message.cols) + " (rings x sectors), this server expects " +
                             std::to_string(expected.rings) + "x" + std::to_string(expected.sectors));
  std::vector<float> values = codec::dequantize_descriptor(message);  // throws DecodeError
  try {
    return ScanContext::from_row_major(message.rows, message.cols, std::move(values));
  } catch (const std::invalid_argument& e) {
    throw codec::DecodeError(std::string("place descriptor: ") + e.what());
  }
}

std::optional<ScanContext> try_from_message(const codec::QuantizedDescriptor& message,
                                            const ScanContextParams& expected, std::string* error) {
  try {
    return from_message(message, expected);
  } catch (const codec::DecodeError& e) {
    if (error) *error = e.what();
    return std::nullopt;
  }
}

}  // namespace colrio::place
