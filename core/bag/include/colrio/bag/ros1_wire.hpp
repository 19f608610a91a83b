#pragma once
// Reads a ROS 1 message body: little-endian, packed (no alignment), strings and variable arrays as
// a uint32 count then the elements (no NUL), time and duration as two 32-bit words. Bounds-checked
// like CdrReader, with the same reading API, so message decoders are written once for both.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>

#include "colrio/bag/bag_error.hpp"

namespace colrio::bag {

class Ros1Reader {
 public:
  Ros1Reader(const std::uint8_t* data, std::size_t size) : data_(data), end_(size) {}

  std::size_t remaining() const { return end_ - pos_; }

  template <class T>
  T read() {
    static_assert(std::is_arithmetic_v<T>, "Ros1Reader::read takes a primitive type");
    require(sizeof(T), "a primitive");
    T value;
    std::memcpy(&value, data_ + pos_, sizeof(T));  // ROS 1 is little-endian, as is every host we build for
    pos_ += sizeof(T);
    return value;
  }
  bool read_bool() { return read<std::uint8_t>() != 0; }

  /// A string: uint32 length, then the bytes (no NUL).
  std::string read_string();

  /// The count of an array whose elements take at least `min_element_size` bytes each, checked
  /// against what is left.
  std::uint32_t read_length(std::size_t min_element_size);

  template <class T>
  void read_array(T* out, std::size_t n) {
    static_assert(std::is_arithmetic_v<T>, "Ros1Reader::read_array takes a primitive type");
    if (n == 0) return;
    require(n * sizeof(T), "an array");
    std::memcpy(out, data_ + pos_, n * sizeof(T));
    pos_ += n * sizeof(T);
  }

  const std::uint8_t* read_bytes(std::size_t n);

  /// No alignment in ROS 1; present so that decoders can call it for CDR and ROS 1 alike.
  void align(std::size_t) {}

 private:
  void require(std::size_t n, const char* what) const;

  const std::uint8_t* data_;
  std::size_t pos_ = 0, end_ = 0;
};

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "Ros1Reader assumes a little-endian host");

}  // namespace colrio::bag
