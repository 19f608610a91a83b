#pragma once
// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320, as zlib and PNG use): crc32("123456789")
// is 0xCBF43926. Guards blob headers and payloads against corruption, not against forgery.
#include <cstddef>
#include <cstdint>

namespace colrio::codec {

/// CRC of `size` bytes; pass the previous result as `crc` to continue over several buffers.
std::uint32_t crc32(const std::uint8_t* data, std::size_t size, std::uint32_t crc = 0);

}  // namespace colrio::codec
