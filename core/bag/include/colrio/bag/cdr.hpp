#pragma once
// Reads a ROS 2 message body: the 4-byte encapsulation header (representation id, options), then
// XCDR1 ("plain CDR"). Primitives are aligned to their own size (8-byte types to 8) counted from
// the end of the header; strings are a uint32 length that counts the terminating NUL, then the
// bytes; sequences are a uint32 count, then the elements. Every read is bounds-checked and throws
// MessageError naming what ran out, so a corrupt or truncated blob never reads past its end.
// The same reading API as Ros1Reader (ros1_wire.hpp), so message decoders are written once.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>

#include "colrio/bag/bag_error.hpp"

namespace colrio::bag {

class CdrReader {
 public:
  /// Checks the encapsulation header: CDR_BE (00 00) or CDR_LE (00 01). Parameter-list and XCDR2
  /// encapsulations, which rosbag2 does not write for ROS messages, are refused by name.
  CdrReader(const std::uint8_t* data, std::size_t size);

  bool little_endian() const { return little_endian_; }
  std::size_t remaining() const { return end_ - pos_; }

  template <class T>
  T read() {
    static_assert(std::is_arithmetic_v<T>, "CdrReader::read takes a primitive type");
    align(sizeof(T));
    require(sizeof(T), "a primitive");
    T value;
    copy_swapped(&value, body_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    return value;
  }
  bool read_bool() { return read<std::uint8_t>() != 0; }

  /// A string: uint32 length including the NUL, the bytes, the NUL.
  std::string read_string();

  /// The count of a sequence whose elements take at least `min_element_size` bytes each, checked
  /// against what is left, so a corrupt count cannot ask for a huge allocation.
  std::uint32_t read_length(std::size_t min_element_size);

  /// `n` primitives of type T into `out` (aligned, byte-swapped as needed).
  template <class T>
  void read_array(T* out, std::size_t n) {
    static_assert(std::is_arithmetic_v<T>, "CdrReader::read_array takes a primitive type");
    if (n == 0) return;
    align(sizeof(T));
    require(n * sizeof(T), "an array");
    for (std::size_t i = 0; i < n; ++i) copy_swapped(out + i, body_ + pos_ + i * sizeof(T), sizeof(T));
    pos_ += n * sizeof(T);
  }

  /// `n` raw bytes (uint8 sequences: no alignment, no swap), valid while the blob lives.
  const std::uint8_t* read_bytes(std::size_t n);

  /// Skips padding to a multiple of `n` bytes from the end of the encapsulation header.
  void align(std::size_t n);

 private:
  void require(std::size_t n, const char* what) const;
  void copy_swapped(void* out, const std::uint8_t* in, std::size_t n) const {
    constexpr bool host_little = __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__;
    if (little_endian_ == host_little) {
      std::memcpy(out, in, n);
      return;
    }
    auto* o = static_cast<std::uint8_t*>(out);
    for (std::size_t i = 0; i < n; ++i) o[i] = in[n - 1 - i];
  }

  const std::uint8_t* body_;  // first byte after the encapsulation header
  std::size_t pos_ = 0, end_ = 0;
  bool little_endian_ = true;
};

}  // namespace colrio::bag
