#pragma once
// The polar context as it travels in the Keyframe message: codec::QuantizedDescriptor with
// rows = rings, cols = sectors and the codes in the same row-major order as ScanContext::values()
// (values[ring * sectors + sector]). The robot encodes with to_message(), the server decodes with
// from_message(); no transpose anywhere. Ring and sector keys are recomputed on decode, not sent.
#include <optional>
#include <string>

#include "colrio/codec/descriptor_codec.hpp"
#include "colrio/place/scan_context.hpp"

namespace colrio::place {

/// Throws std::invalid_argument for an empty descriptor.
codec::QuantizedDescriptor to_message(const ScanContext& descriptor);

/// Throws codec::DecodeError if the message is malformed (value count is not rows * cols, bad
/// scale, zero rows or columns) or its shape differs from `expected` (a robot configured with
/// other rings/sectors than the server: its distances would be meaningless).
ScanContext from_message(const codec::QuantizedDescriptor& message, const ScanContextParams& expected);

/// from_message for receivers that keep a bad keyframe aside instead of failing: nullopt, with
/// the reason in *error if given.
std::optional<ScanContext> try_from_message(const codec::QuantizedDescriptor& message,
                                            const ScanContextParams& expected, std::string* error = nullptr);

}  // namespace colrio::place
