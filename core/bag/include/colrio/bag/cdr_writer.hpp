#pragma once
// Writes a ROS 2 message body the way rosbag2 stores it and CdrReader (cdr.hpp) reads it: the
// 4-byte CDR_LE encapsulation header 00 01 00 00, then little-endian XCDR1. Primitives are aligned
// to their own size counted from the end of the header; strings are a uint32 length that counts
// the NUL, the bytes, the NUL; sequences are a uint32 count, then the elements. Nothing is padded
// after the last field. The same writing API as Ros1Writer (ros1_writer.hpp), so message encoders
// are written once for both.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

namespace colrio::bag {

class CdrWriter {
 public:
  /// Clears `out` and writes the encapsulation header into it; the body is appended to it.
  explicit CdrWriter(std::vector<std::uint8_t>& out);

  template <class T>
  void write(T value) {
    static_assert(std::is_arithmetic_v<T>, "CdrWriter::write takes a primitive type");
    align(sizeof(T));
    append(&value, sizeof(T));  // little-endian host (static_assert in ros1_wire.hpp)
  }
  void write_bool(bool value) { write<std::uint8_t>(value ? 1 : 0); }

  /// uint32 length including the NUL, the bytes, the NUL.
  void write_string(const std::string& text);

  /// The element count of a sequence; throws MessageError above 2^32 - 1.
  void write_length(std::size_t count);

  /// `n` primitives, aligned once to their size (no padding between elements).
  template <class T>
  void write_array(const T* values, std::size_t n) {
    static_assert(std::is_arithmetic_v<T>, "CdrWriter::write_array takes a primitive type");
    if (n == 0) return;
    align(sizeof(T));
    append(values, n * sizeof(T));
  }

  /// `n` raw bytes (uint8 sequences: no alignment).
  void write_bytes(const std::uint8_t* data, std::size_t n) { append(data, n); }

  /// Zero padding to a multiple of `n` bytes from the end of the encapsulation header.
  void align(std::size_t n);

  /// Bytes written so far, header included.
  std::size_t size() const { return out_.size(); }

 private:
  void append(const void* data, std::size_t n);

  std::vector<std::uint8_t>& out_;
};

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "CdrWriter writes CDR_LE from host order");

}  // namespace colrio::bag
