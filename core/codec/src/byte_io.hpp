#pragma once
// Little-endian byte writing and bounds-checked reading for the codec's wire formats (private).
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "colrio/codec/decode_error.hpp"

namespace colrio::codec::detail {

inline std::uint32_t zigzag(std::int64_t v) {
  return static_cast<std::uint32_t>((static_cast<std::uint64_t>(v) << 1) ^
                                    static_cast<std::uint64_t>(v >> 63));
}
inline std::int64_t unzigzag(std::uint32_t u) {
  return static_cast<std::int64_t>(u >> 1) ^ -static_cast<std::int64_t>(u & 1u);
}

inline std::uint32_t float_bits(float f) {
  std::uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  return u;
}
inline float bits_float(std::uint32_t u) {
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

struct ByteWriter {
  std::vector<std::uint8_t>& out;

  void u8(std::uint8_t v) { out.push_back(v); }
  void u16(std::uint16_t v) {
    out.push_back(static_cast<std::uint8_t>(v));
    out.push_back(static_cast<std::uint8_t>(v >> 8));
  }
  void u32(std::uint32_t v) {
    for (int shift = 0; shift < 32; shift += 8)
      out.push_back(static_cast<std::uint8_t>(v >> shift));
  }
  void f32(float v) { u32(float_bits(v)); }
  /// LEB128: 7 bits per byte, high bit set on every byte but the last (at most 5 bytes).
  void varint(std::uint32_t v) {
    while (v >= 0x80u) {
      out.push_back(static_cast<std::uint8_t>(v | 0x80u));
      v >>= 7;
    }
    out.push_back(static_cast<std::uint8_t>(v));
  }
};

/// Reads from [data, data + size); every read checks the remaining length and throws DecodeError
/// naming `what` (the stream being read) when the bytes run out.
struct ByteReader {
  const std::uint8_t* data;
  std::size_t size;
  std::size_t pos = 0;

  std::size_t remaining() const { return size - pos; }
  void need(std::size_t n, const char* what) const {
    if (n > remaining())
      throw DecodeError(std::string("payload truncated in ") + what + " at byte " +
                        std::to_string(pos) + " of " + std::to_string(size));
  }
  std::uint8_t u8(const char* what) {
    need(1, what);
    return data[pos++];
  }
  std::uint16_t u16(const char* what) {
    need(2, what);
    const auto v = static_cast<std::uint16_t>(data[pos] | (data[pos + 1] << 8));
    pos += 2;
    return v;
  }
  std::uint32_t u32(const char* what) {
    need(4, what);
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(data[pos + i]) << (8 * i);
    pos += 4;
    return v;
  }
  float f32(const char* what) { return bits_float(u32(what)); }
  std::uint32_t varint(const char* what) {
    std::uint32_t v = 0;
    for (int i = 0; i < 5; ++i) {
      const std::uint8_t byte = u8(what);
      if (i == 4 && byte > 0x0Fu)
        throw DecodeError(std::string("varint in ") + what + " at byte " + std::to_string(pos - 1) +
                          " exceeds 32 bits");
      v |= static_cast<std::uint32_t>(byte & 0x7Fu) << (7 * i);
      if (!(byte & 0x80u)) return v;
    }
    return v;  // unreachable: the fifth byte is at most 0x0F, so its high bit is clear
  }
};

/// Packs bit fields most significant bit first; the last byte is padded with zeros.
struct BitWriter {
  std::vector<std::uint8_t>& out;
  std::uint64_t pending = 0;  // the low pending_bits bits are not yet written
  int pending_bits = 0;       // < 8 between calls

  void bits(std::uint64_t value, int count) {  // count <= 64
    if (count > 32) {
      bits(value >> 32, count - 32);
      count = 32;
    }
    pending = pending << count | (value & ((std::uint64_t{1} << count) - 1));
    pending_bits += count;
    while (pending_bits >= 8) {
      pending_bits -= 8;
      out.push_back(static_cast<std::uint8_t>(pending >> pending_bits));
    }
  }
  void flush() {
    if (pending_bits) out.push_back(static_cast<std::uint8_t>(pending << (8 - pending_bits)));
    pending = 0;
    pending_bits = 0;
  }
};

/// Reads what BitWriter wrote from [data, data + size); throws DecodeError naming `what` when a
/// read would pass the end.
struct BitReader {
  const std::uint8_t* data;
  std::size_t size;
  std::size_t next_byte = 0;
  std::uint64_t pending = 0;  // the low pending_bits bits are the next to read
  int pending_bits = 0;

  std::uint64_t bits(int count, const char* what) {  // count <= 64
    if (count > 32) {
      const std::uint64_t high = bits(count - 32, what);
      return high << 32 | bits(32, what);
    }
    while (pending_bits < count) {
      if (next_byte == size) throw DecodeError(std::string("payload truncated in ") + what);
      pending = pending << 8 | data[next_byte++];
      pending_bits += 8;
    }
    pending_bits -= count;
    const std::uint64_t v = (pending >> pending_bits) & ((std::uint64_t{1} << count) - 1);
    pending &= (std::uint64_t{1} << pending_bits) - 1;
    return v;
  }
  /// True when every byte was consumed and the unread bits of the last one are zero.
  bool at_end_with_zero_padding() const { return next_byte == size && pending == 0; }
};

}  // namespace colrio::codec::detail
