#pragma once
// Writes a ROS 1 message body as Ros1Reader (ros1_wire.hpp) reads it: little-endian, packed,
// strings and variable arrays as a uint32 count then the elements (no NUL). The same writing API
// as CdrWriter (cdr_writer.hpp), so message encoders are written once for both.
#include <cstddef>
#include <cstdint>
#include <string>
#include <type_traits>
#include <vector>

namespace colrio::bag {

class Ros1Writer {
 public:
  /// Clears `out`; the message is appended to it.
  explicit Ros1Writer(std::vector<std::uint8_t>& out) : out_(out) { out_.clear(); }

  template <class T>
  void write(T value) {
    static_assert(std::is_arithmetic_v<T>, "Ros1Writer::write takes a primitive type");
    append(&value, sizeof(T));  // ROS 1 is little-endian, as is the host (ros1_wire.hpp)
  }
  void write_bool(bool value) { write<std::uint8_t>(value ? 1 : 0); }

  /// uint32 length, then the bytes (no NUL).
  void write_string(const std::string& text);

  /// The element count of a variable array; throws MessageError above 2^32 - 1.
  void write_length(std::size_t count);

  template <class T>
  void write_array(const T* values, std::size_t n) {
    static_assert(std::is_arithmetic_v<T>, "Ros1Writer::write_array takes a primitive type");
    append(values, n * sizeof(T));
  }

  void write_bytes(const std::uint8_t* data, std::size_t n) { append(data, n); }

  /// No alignment in ROS 1; present so that encoders can call it for CDR and ROS 1 alike.
  void align(std::size_t) {}

  std::size_t size() const { return out_.size(); }

 private:
  void append(const void* data, std::size_t n) {
    const auto* bytes = static_cast<const std::uint8_t*>(data);
    out_.insert(out_.end(), bytes, bytes + n);
  }

  std::vector<std::uint8_t>& out_;
};

}  // namespace colrio::bag
